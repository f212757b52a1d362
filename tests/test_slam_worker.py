"""The SLAM child's own arithmetic (quaternions) and the runner's split of a run's time."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lightning_pipe.slam.runner import worker_phases
from lightning_pipe.slam.worker import _tum_line, rotation_to_quaternion


def _canonical(q: np.ndarray) -> np.ndarray:
    return -q if q[3] < 0 else q


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_quaternion_matches_scipy(seed):
    r = Rotation.random(random_state=seed).as_matrix()
    q = rotation_to_quaternion(r)
    assert np.linalg.norm(q) == pytest.approx(1.0) and q[3] >= 0
    assert np.allclose(q, _canonical(Rotation.from_matrix(r).as_quat()), atol=1e-12)


@pytest.mark.parametrize("r", [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]),
                               np.diag([-1.0, -1, 1]),
                               Rotation.from_euler("z", [[np.pi - 1e-9]]).as_matrix()[0]])
def test_quaternion_of_half_turns_is_stable(r):
    q = rotation_to_quaternion(r)
    assert np.allclose(Rotation.from_quat(q).as_matrix(), r, atol=1e-9)


def test_tum_line_is_position_then_xyzw():
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("x", [[0.5]]).as_matrix()[0]
    pose[:3, 3] = [1.0, 2.0, 3.0]
    fields = [float(v) for v in _tum_line(4.5, pose).split()]
    assert fields[:4] == [4.5, 1.0, 2.0, 3.0]
    assert np.allclose(fields[4:], Rotation.from_euler("x", [[0.5]]).as_quat()[0], atol=1e-9)


def test_worker_phases_split_the_child_wall_time():
    timing = {"t_start": 100.2, "t_imported": 100.5, "t_loop_end": 107.0, "t_done": 107.01,
              "vocab_load_s": 0.7, "loop_s": 5.6}
    phases = worker_phases(timing, spawned=100.0, ended=107.1)
    assert phases == {"start": 0.2, "imports": 0.3, "vocab_load": 0.7, "setup_other": 0.2,
                      "loop": 5.6, "exit": 0.1}
    assert sum(phases.values()) == pytest.approx(7.1)
    assert worker_phases({"vocab_load_s": 1.0}, 0.0, 1.0) == {}  # an older worker: no stamps


def test_raise_priority_reports_what_is_in_force():
    """The engine asks for a raised priority; refused (unprivileged), it says so (None)."""
    import multiprocessing as mp

    from lightning_pipe.slam.worker import raise_priority

    target = min(19, os.getpriority(os.PRIO_PROCESS, 0) + 1)  # lowering is always allowed

    def child(queue):
        queue.put(raise_priority(target))

    queue = mp.get_context("fork").Queue()
    proc = mp.get_context("fork").Process(target=child, args=(queue,))
    proc.start()
    proc.join(10)
    assert queue.get(timeout=5) == target
