"""bench/light_independent_loss.py: a frame counts as lost everywhere only when every run of
every constant condition lost it, and non-constant schedules are not asked."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import light_independent_loss as lil  # noqa: E402


def test_stretches_are_the_frames_lost_in_every_run():
    lost = np.array([[0, 1, 1, 1, 0, 1, 1],
                     [0, 1, 1, 0, 0, 1, 1],
                     [1, 1, 1, 1, 0, 1, 1]], dtype=bool)
    assert lil.lost_everywhere(lost) == [(1, 3), (5, 7)]  # an open end is closed at T


def test_one_run_that_tracks_a_frame_takes_it_out():
    lost = np.ones((4, 5), dtype=bool)
    lost[2, 2] = False
    assert lil.lost_everywhere(lost) == [(0, 2), (3, 5)]
    assert lil.lost_everywhere(np.zeros((2, 3), dtype=bool)) == []


def _states(path: Path, states: list[str]) -> None:
    path.mkdir(parents=True)
    rows = ["frame_index,timestamp_s,state,tracked_points"] + [
        f"{i},{0.1 * (i + 1):.1f},{s},0" for i, s in enumerate(states)]
    (path / "states.csv").write_text("\n".join(rows) + "\n")


def test_only_constant_conditions_are_read(tmp_path):
    _states(tmp_path / "const000" / "run0", ["OK", "LOST", "LOST"])
    _states(tmp_path / "real100" / "run0", ["OK", "LOST", "OK", "OK"])
    _states(tmp_path / "oracle" / "run0", ["OK", "OK", "OK"])  # a schedule: not asked
    names, lost = lil.sequence_losses(tmp_path)
    assert names == ["const000/run0", "real100/run0"]
    assert lost.shape == (2, 3)  # cut to the shortest run
    assert lil.lost_everywhere(lost) == [(1, 2)]


def test_a_sequence_without_constant_runs_is_an_error(tmp_path):
    _states(tmp_path / "oracle" / "run0", ["OK"])
    with pytest.raises(SystemExit, match="no runs of a constant condition"):
        lil.sequence_losses(tmp_path)
