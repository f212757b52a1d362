"""Trajectory metrics: path length, sustained tracking, per-map alignment, C, WRMSE, power."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lightning_pipe.evaluation.metrics import (
    associate,
    label_tracked_poses,
    light_and_power,
    map_epochs,
    path_length,
    score_trajectory,
    sustained_stretches,
    trajectory_ratio,
    weighted_rmse,
)


def helix(n: int) -> tuple[np.ndarray, np.ndarray]:
    t = 10.0 + 0.1 * np.arange(n)
    a = np.linspace(0, 3 * np.pi, n)
    return t, np.stack([np.cos(a), np.sin(a), 0.1 * a], axis=1)


def similarity(xyz: np.ndarray, scale: float, seed: int = 0) -> np.ndarray:
    r = Rotation.random(random_state=seed).as_matrix()
    return scale * xyz @ r.T + np.array([3.0, -2.0, 0.5])


def test_path_length():
    assert path_length(np.array([[0, 0, 0], [3, 4, 0], [3, 4, 1.0]])) == pytest.approx(6.0)
    assert path_length(np.zeros((1, 3))) == 0.0 and path_length(np.zeros((0, 3))) == 0.0


@given(st.lists(st.booleans(), max_size=60), st.integers(1, 12))
@settings(max_examples=80, deadline=None)
def test_sustained_stretches_are_long_ok_runs(ok, min_run):
    ok = np.array(ok, dtype=bool)
    ids = sustained_stretches(ok, min_run)
    assert np.all(ok[ids >= 0])                          # only OK frames count
    for s in np.unique(ids[ids >= 0]):
        where = np.flatnonzero(ids == s)
        assert len(where) >= min_run and np.all(np.diff(where) == 1)
        # Maximal: the frames around the stretch are not OK.
        assert where[0] == 0 or not ok[where[0] - 1]
        assert where[-1] == len(ok) - 1 or not ok[where[-1] + 1]
    # Every OK run that long is counted.
    runs = "".join("1" if v else "0" for v in ok).split("0")
    assert sum(len(r) for r in runs if len(r) >= min_run) == int((ids >= 0).sum())


def test_map_epochs_split_at_resets_not_relocalisation():
    states = ["NOT_INITIALIZED", "OK", "OK", "RECENTLY_LOST", "OK", "LOST",
              "NOT_INITIALIZED", "OK", "OK"]
    e = map_epochs(states)
    assert e[1] == e[2] == e[4]          # relocalised in the same map
    assert e[7] == e[8] != e[4]          # a new map after LOST


def test_exact_similarity_scores_perfectly():
    t, gt = helix(80)
    est = similarity(gt, 0.37)
    mono = score_trajectory(t, gt, t, est, "mono")
    assert mono.usable and mono.ate < 1e-9 and mono.c == pytest.approx(1.0)
    assert mono.wrmse == pytest.approx(mono.ate) and mono.scales[0] == pytest.approx(1 / 0.37)
    # Stereo may not rescale: a wrong scale shows in C and ATE.
    stereo = score_trajectory(t, gt, t, est, "stereo")
    assert stereo.ate > 0.1 and stereo.c == pytest.approx(0.37, abs=0.02)
    assert stereo.wrmse == pytest.approx(stereo.ate / stereo.c ** 2)


def test_half_tracked_run_has_half_the_ratio():
    t, gt = helix(100)
    est = similarity(gt, 2.0)
    half = score_trajectory(t, gt, t[:50], est[:50], "mono")
    assert half.c == pytest.approx(path_length(gt[:50]) / path_length(gt), rel=1e-6)
    assert half.t_gt_m == pytest.approx(path_length(gt))


def test_two_maps_are_aligned_separately():
    t, gt = helix(60)
    est = np.concatenate([similarity(gt[:30], 0.5, seed=1), similarity(gt[30:], 3.0, seed=2)])
    groups = np.repeat([0, 1], 30)
    joint = score_trajectory(t, gt, t, est, "mono")
    split = score_trajectory(t, gt, t, est, "mono", groups=groups, stretches=groups)
    assert split.ate < 1e-9 and joint.ate > 0.1
    assert split.groups == 2 and split.stretches == 2
    # The step between the two maps is not path: T_pred = sum of the two halves.
    assert split.t_pred_m == pytest.approx(path_length(gt[:30]) + path_length(gt[30:]))


def test_unusable_runs():
    t, gt = helix(20)
    empty = score_trajectory(t, gt, np.empty(0), np.empty((0, 3)), "mono")
    assert not empty.usable and empty.c == 0.0 and math.isnan(empty.ate)
    assert empty.wrmse == math.inf
    js = empty.to_json()
    assert js["ATE"] is None and js["WRMSE"] is None and js["C"] == 0.0
    two = score_trajectory(t, gt, t[:2], gt[:2], "mono")        # too few to align
    assert not two.usable
    still = score_trajectory(t, gt, t, np.ones_like(gt), "mono")  # degenerate alignment
    assert not still.usable
    far = score_trajectory(t, gt, t + 100.0, gt, "mono")          # nothing associates
    assert not far.usable


def test_ratio_and_wrmse_edge_cases():
    assert trajectory_ratio(10.0, 10.0) == (1.0, 1.0)
    assert trajectory_ratio(25.0, 10.0)[0] == 0.0           # clipped, not negative
    assert trajectory_ratio(25.0, 10.0)[1] == 2.5
    assert trajectory_ratio(12.0, 10.0)[0] == pytest.approx(0.8)
    assert weighted_rmse(0.5, 0.5) == pytest.approx(2.0)
    assert weighted_rmse(0.5, 0.0) == math.inf
    assert weighted_rmse(math.nan, 0.9) == math.inf


def test_association_tolerance():
    gt_t = np.arange(10) * 0.1
    gi, ei = associate(gt_t, gt_t[::2] + 0.004)
    assert np.array_equal(gi, np.arange(0, 10, 2)) and np.array_equal(ei, np.arange(5))
    gi, _ = associate(gt_t, gt_t[::2] + 0.02)
    assert len(gi) == 0


def _evo_pairs(gt_t: np.ndarray, est_t: np.ndarray, max_diff: float) -> tuple[list, list]:
    """The timestamps evo's own ``associate_trajectories`` (as evo_ape calls it) pairs."""
    from evo.core.sync import associate_trajectories
    from evo.core.trajectory import PoseTrajectory3D

    def traj(t: np.ndarray) -> PoseTrajectory3D:
        return PoseTrajectory3D(positions_xyz=np.zeros((len(t), 3)),
                                orientations_quat_wxyz=np.tile([1.0, 0, 0, 0], (len(t), 1)),
                                timestamps=t)

    ref, est = associate_trajectories(traj(gt_t), traj(est_t), max_diff=max_diff)
    return list(ref.timestamps), list(est.timestamps)


def test_association_at_equal_lengths_goes_evos_way():
    """At equal lengths evo matches the estimate against the reference; the greedy match
    pairs 2 poses the other way round and 3 evo's way here."""
    gt_t, est_t = np.array([0.0, 0.1, 0.2]), np.array([0.004, 0.006, 0.2])
    gi, ei = associate(gt_t, est_t, 0.01)
    assert (list(gt_t[gi]), list(est_t[ei])) == _evo_pairs(gt_t, est_t, 0.01)
    assert len(gi) == 3


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 2.0), min_size=1, max_size=12),
       st.lists(st.floats(0.0, 2.0), min_size=1, max_size=12))
def test_association_equals_evo_property(gt, est):
    gt_t, est_t = np.unique(np.round(gt, 3)), np.unique(np.round(est, 3))
    from evo.core.sync import SyncException

    gi, ei = associate(gt_t, est_t, 0.05)
    try:
        expected = _evo_pairs(gt_t, est_t, 0.05)
    except SyncException:  # evo refuses trajectories with no pair at all
        expected = ([], [])
    assert (list(gt_t[gi]), list(est_t[ei])) == expected


def test_label_tracked_poses_counts_only_sustained_ok():
    states = ["NOT_INITIALIZED"] * 3 + ["OK"] + ["LOST", "NOT_INITIALIZED"] + ["OK"] * 12
    st_t = 0.1 * np.arange(len(states))
    est_t = st_t[[i for i, s in enumerate(states) if s == "OK"]]
    group, stretch = label_tracked_poses(est_t, st_t, states, min_run=10)
    assert stretch[0] == -1                     # the isolated OK after a reset
    assert np.all(stretch[1:] == 0) and len(set(group[1:])) == 1
    _, none = label_tracked_poses(est_t + 5.0, st_t, states, min_run=10)
    assert np.all(none == -1)                   # poses without a state row do not count


def test_light_and_power():
    mu, p = light_and_power(np.array([0.0, 1.0, 0.86]))
    assert mu == pytest.approx(0.62) and p == pytest.approx(21.3636 * 0.62 + 9.5455)
    assert light_and_power([0.5], slope=10, intercept=1) == (0.5, 6.0)
    with pytest.raises(ValueError):
        light_and_power([])
