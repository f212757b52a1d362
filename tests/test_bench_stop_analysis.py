"""bench/stop_analysis.py: standing frames are found from the ground-truth steps alone, and a
run's tracked share counts only the frames asked for."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import stop_analysis  # noqa: E402

from lightning_pipe.errors import InputError  # noqa: E402


def test_standing_frames_are_the_ones_that_do_not_move():
    step = np.full(12, 0.05)
    step[5:9] = 0.0  # stands on frames 5..8, then walks on from where it stood
    walk = np.cumsum(step)[:, None] * np.array([1.0, 0.5, 0.0])
    mask = stop_analysis.standing_frames(walk, still=0.2)
    assert np.flatnonzero(mask).tolist() == [5, 6, 7, 8]
    assert not mask[0]  # the first frame has no step


def test_tracked_share_counts_only_the_frames_asked_for(tmp_path):
    states = tmp_path / "states.csv"
    rows = ["frame_index,timestamp_s,state"] + [
        f"{i},{0.1 * (i + 1):.1f},{'OK' if i % 2 == 0 else 'LOST'}" for i in range(10)]
    states.write_text("\n".join(rows) + "\n")
    assert stop_analysis.tracked_share(states, np.array([0, 2, 4])) == 1.0
    assert stop_analysis.tracked_share(states, np.array([1, 2, 3, 4])) == 0.5
    assert np.isnan(stop_analysis.tracked_share(states, np.array([42])))


def test_tracked_share_refuses_a_states_file_without_its_header(tmp_path):
    states = tmp_path / "states.csv"
    states.write_text("0,0.1,OK\n")
    with pytest.raises(InputError, match="states.csv"):
        stop_analysis.tracked_share(states, np.array([0]))
