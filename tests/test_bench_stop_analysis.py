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


def _tum_line(t: float, x: float) -> str:
    return f"{1.7e9 + t:.9f} {x:.6f} 0.0 0.8 0.0 0.0 0.0 1.0"


def test_online_report_finds_the_stop_and_ilc_level_there(tmp_path):
    # An online run that walks 4 frames, stands 4, walks 4; ILC dims to 30 % while standing.
    step = np.r_[0.0, np.full(3, 0.1), np.zeros(4), np.full(4, 0.1)]
    x = np.cumsum(step)
    run = tmp_path / "results/online/hall"
    run.mkdir(parents=True)
    (run / "ilc.tum").write_text("\n".join(_tum_line(0.1 * i, v) for i, v in enumerate(x)) + "\n")
    levels = [0.3 if 4 <= i <= 7 else 0.9 for i in range(12)]
    (run / "ilc_levels.csv").write_text(
        "frame_index,timestamp_ns,time_s,level,level_index,decided\n"
        + "".join(f"{i},{i},{0.1 * i:.1f},{lv:.4f},{round(lv * 10)},0\n"
                  for i, lv in enumerate(levels)))
    evals = tmp_path / "results/eval/online/hall"
    evals.mkdir(parents=True)
    for cond, ok_while_standing in (("ilc", True), ("fixed100", False), ("fixed030", True)):
        (evals / f"{cond}.json").write_text(
            '{"runs": [{"C": 0.9, "WRMSE": 0.2, "tracked_fraction": 1.0}]}')
        slam = tmp_path / f"results/slam/online/hall/{cond}/run0"
        slam.mkdir(parents=True)
        states = ["frame_index,timestamp_s,state"] + [
            f"{i},{0.1 * (i + 1):.1f},{'OK' if ok_while_standing or not 4 <= i <= 7 else 'LOST'}"
            for i in range(12)]
        (slam / "states.csv").write_text("\n".join(states) + "\n")
    lines = stop_analysis.online_report(tmp_path, "hall", still=0.2)
    assert lines[0] == "## online hall: 4 of 12 frames standing"
    assert lines[1].startswith("  ilc: 30% standing, 90% elsewhere")
    assert lines[2].startswith("  ilc ") and lines[2].endswith("standing tracked [1.00]")
    assert lines[3].startswith("  fixed100") and lines[3].endswith("standing tracked [0.00]")
    # A level run by name beyond the table's three comes after them.
    assert lines[4].startswith("  fixed030") and lines[4].endswith("standing tracked [1.00]")
    assert len(lines) == 5  # no fixed000 evaluation: that condition is left out
