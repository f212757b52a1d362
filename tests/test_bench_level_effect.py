"""bench/level_effect.py: the level effect is the one-way ANOVA it says, only fully tracked
constant levels enter the pool, and the tracked-point ratio compares like with like."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import level_effect as le  # noqa: E402


def _cond(wrmse, tracked):
    return {"runs": [{"WRMSE": w, "tracked_fraction": t} for w, t in zip(wrmse, tracked, strict=True)]}


def test_only_constant_levels_whose_every_run_tracked_enter():
    conditions = {
        "const000": _cond([5.0, 6.0], [0.3, 0.3]),
        "const050": _cond([0.2, 0.3], [1.0, 1.0]),
        "const090": _cond([0.2, 9.0], [1.0, 0.6]),   # one run lost frames: out
        "const100": _cond([0.1, 0.2, 0.3], [1.0, 1.0, 1.0]),
        "oracle": _cond([0.1, 0.1], [1.0, 1.0]),     # not a constant level
    }
    assert le.fully_tracked_levels(conditions) == {50: [0.2, 0.3], 100: [0.1, 0.2, 0.3]}


def test_level_effect_is_the_one_way_anova():
    groups = {20: [1.0, 3.0], 50: [2.0, 4.0], 100: [3.0, 5.0, 99.0]}  # 100 %'s third run unused
    effect = le.level_effect(groups)
    assert effect.levels == (20, 50, 100)
    assert effect.mean == pytest.approx(3.0)
    assert effect.within_sd == pytest.approx(np.sqrt(2.0))       # each level's variance is 2
    assert effect.between_sd == pytest.approx(1.0)               # means 2, 3, 4
    assert effect.f_ratio == pytest.approx(2 * 1.0 / 2.0)
    assert effect.trend_per_100 == pytest.approx(np.polyfit([0.2, 0.5, 1.0], [2, 3, 4], 1)[0])


def test_level_effect_needs_three_levels_of_two_runs():
    with pytest.raises(ValueError):
        le.level_effect({50: [0.1, 0.2], 100: [0.1, 0.2]})
    with pytest.raises(ValueError):
        le.level_effect({30: [0.1], 50: [0.1, 0.2], 100: [0.1, 0.2]})


def test_switch_share_counts_level_changes():
    assert le.switch_share(np.array([3, 3, 4, 4, 2])) == pytest.approx(0.5)
    assert le.switch_share(np.array([7])) == 0.0


def test_point_ratio_bins_by_the_step_into_the_frame():
    idx = np.array([5, 5, 6, 9, 9])
    constant = {5: np.full(5, 100.0), 6: np.full(5, 200.0), 9: np.array([1, 1, 1, 400, 0.0])}
    points = np.array([100.0, 90.0, 220.0, 200.0, 50.0])
    ok = np.array([True, True, True, True, True])
    bins = le.point_ratio_by_step(idx, [(points, ok)], constant)
    # frame 1: step 0, 90/100; frame 2: step 1, 220/200; frame 3: step 3, 200/400;
    # frame 4: the constant runs tracked nothing there, left out
    assert bins == {"0": (pytest.approx(0.9), 1), "0.1": (pytest.approx(1.1), 1),
                    "0.2-0.3": (pytest.approx(0.5), 1)}
    lost = np.array([True, False, True, True, True])
    assert "0" not in le.point_ratio_by_step(idx, [(points, lost)], constant)


def test_read_points(tmp_path):
    path = tmp_path / "states.csv"
    path.write_text("frame_index,timestamp_s,state,tracked_points\n0,1.0,OK,12\n"
                    "1,1.1,RECENTLY_LOST,0\n")
    points, ok = le.read_points(path)
    assert points.tolist() == [12.0, 0.0] and ok.tolist() == [True, False]
