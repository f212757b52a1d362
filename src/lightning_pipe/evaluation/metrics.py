"""Trajectory metrics of the paper's tables: ATE RMSE, trajectory ratio C, WRMSE, light, power.

Definitions (pure numpy; association and Umeyama alignment are evo's):

- **Association**: estimate and ground truth poses are paired by timestamp exactly as
  ``evo_ape`` does (``evo.core.sync.matching_time_indices``, nearest stamp within
  ``max_diff`` seconds, starting from the shorter trajectory).
- **Alignment**: Umeyama, Sim(3) for monocular (scale is unobservable), SE(3) for stereo.
  Each *alignment group* (one SLAM map, see below) gets its own alignment.
- **ATE**: RMSE of the translation error of all counted poses after alignment (what
  ``evo_ape tum GT EST -as`` prints as rmse when there is one group).
- **T_gt**: path length (sum of ‖Δposition‖ of consecutive poses) of the *whole* ground
  truth trajectory — a run that tracks half the sequence has T_pred ≈ T_gt / 2.
- **T_pred**: path length of the *aligned* estimate, summed over tracked stretches; steps
  between stretches (untracked gaps, map changes) are not counted.
- **C** = 1 − |T_pred − T_gt| / T_gt, clipped to [0, 1] (an estimate more than twice as
  long as the truth scores 0, not below); ``length_ratio`` = T_pred / T_gt is kept too.
- **WRMSE** = ATE / C². A run with no usable trajectory (fewer than 3 counted poses, no
  association, degenerate alignment) has C = 0, ATE = NaN and WRMSE = +inf.

With per-frame tracker states (ORB-SLAM3 runs), only *sustained tracking* counts: a tracked
stretch is a run of at least ``min_run`` consecutive frames in state ``OK`` (isolated ``OK``
frames right after a map reset do not count). A new map starts after any frame in state
``NOT_INITIALIZED``, ``LOST`` (ORB-SLAM3 resets or creates a map there) or before the first
image; ``RECENTLY_LOST`` followed by ``OK`` is a relocalisation in the same map. Stretches
of the same map are aligned together; different maps separately (their frames and, for
monocular, their scales are unrelated). Without states the whole estimate is one stretch
and one group, which is exactly ``evo_ape -as``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from lightning_pipe.power import DEFAULT_POWER, PowerModel

OK_STATE = "OK"
MAP_RESET_STATES = frozenset({"NOT_INITIALIZED", "LOST", "NO_IMAGES_YET", "SYSTEM_NOT_READY"})
MIN_POSES_TO_ALIGN = 3


def path_length(xyz: np.ndarray) -> float:
    """Sum of distances between consecutive positions of an (N, 3) array."""
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if len(xyz) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())


def sustained_stretches(ok: np.ndarray, min_run: int) -> np.ndarray:
    """Stretch id per frame for runs of >= ``min_run`` consecutive True; -1 elsewhere."""
    ok = np.asarray(ok, dtype=bool)
    out = np.full(len(ok), -1, dtype=np.int64)
    if len(ok) == 0:
        return out
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    stretch = 0
    for lo, hi in zip(starts, stops, strict=True):
        if hi - lo >= max(1, min_run):
            out[lo:hi] = stretch
            stretch += 1
    return out


def map_epochs(states: Sequence[str]) -> np.ndarray:
    """Map id per frame: a new id starts after every frame whose state resets the map."""
    resets = np.array([s in MAP_RESET_STATES for s in states], dtype=np.int64)
    return np.cumsum(resets)


def associate(gt_t: np.ndarray, est_t: np.ndarray, max_diff: float = 0.01
              ) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (gt, est) matched by nearest timestamp, as ``evo.core.sync`` pairs them.

    evo's ``associate_trajectories`` matches the shorter trajectory against the longer and,
    at equal lengths, the estimate against the reference (its ``second_longer`` test is
    strict); the greedy matching can pair differently in the two directions, so ties go the
    same way here."""
    from evo.core.sync import matching_time_indices

    gt_t, est_t = np.asarray(gt_t, np.float64), np.asarray(est_t, np.float64)
    if len(gt_t) == 0 or len(est_t) == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    if len(gt_t) >= len(est_t):
        est_idx, gt_idx = matching_time_indices(est_t, gt_t, max_diff)
    else:
        gt_idx, est_idx = matching_time_indices(gt_t, est_t, max_diff)
    return np.asarray(gt_idx, np.int64), np.asarray(est_idx, np.int64)


def umeyama(est_xyz: np.ndarray, gt_xyz: np.ndarray, with_scale: bool
            ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(R, t, s) mapping estimate onto ground truth, or None when degenerate."""
    from evo.core.geometry import GeometryException, umeyama_alignment

    if len(est_xyz) < MIN_POSES_TO_ALIGN:
        return None
    try:
        r, t, s = umeyama_alignment(np.asarray(est_xyz, np.float64).T,
                                    np.asarray(gt_xyz, np.float64).T, with_scale)
    except GeometryException:
        return None
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t)) and math.isfinite(s) and s > 0):
        return None
    return r, t, float(s)


@dataclass
class TrajectoryScore:
    """The metrics of one estimate against ground truth (see the module docstring)."""

    c: float
    ate: float
    wrmse: float
    length_ratio: float
    t_pred_m: float
    t_gt_m: float
    poses_used: int
    poses_given: int
    groups: int
    stretches: int
    scales: list[float]
    usable: bool

    def to_json(self) -> dict:
        """JSON-safe dict with the paper's names (C, ATE, WRMSE); non-finite -> null."""
        names = {"c": "C", "ate": "ATE", "wrmse": "WRMSE"}
        return {names.get(k, k): (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


def trajectory_ratio(t_pred: float, t_gt: float) -> tuple[float, float]:
    """(C clipped to [0, 1], raw length ratio T_pred / T_gt)."""
    if not t_gt > 0:
        return 0.0, math.nan
    return min(1.0, max(0.0, 1.0 - abs(t_pred - t_gt) / t_gt)), t_pred / t_gt


def weighted_rmse(ate: float, c: float) -> float:
    """WRMSE = ATE / C²; +inf when C = 0 or the ATE is undefined."""
    if not math.isfinite(ate) or c <= 0:
        return math.inf
    return ate / c**2


def score_trajectory(gt_t: np.ndarray, gt_xyz: np.ndarray, est_t: np.ndarray,
                     est_xyz: np.ndarray, mode: str, groups: np.ndarray | None = None,
                     stretches: np.ndarray | None = None, max_diff: float = 0.01
                     ) -> TrajectoryScore:
    """Score an estimate; ``groups``/``stretches`` label each estimate pose (None: one each).

    Estimate poses labelled -1 in ``stretches`` are ignored (not sustained tracking).
    """
    if mode not in ("mono", "stereo"):
        raise ValueError(f"mode must be 'mono' or 'stereo', got {mode!r}")
    gt_xyz = np.asarray(gt_xyz, np.float64).reshape(-1, 3)
    est_xyz = np.asarray(est_xyz, np.float64).reshape(-1, 3)
    est_t = np.asarray(est_t, np.float64)
    n_given = len(est_t)
    groups = np.zeros(n_given, np.int64) if groups is None else np.asarray(groups, np.int64)
    stretches = np.zeros(n_given, np.int64) if stretches is None \
        else np.asarray(stretches, np.int64)
    keep = stretches >= 0
    est_t, est_xyz, groups, stretches = est_t[keep], est_xyz[keep], groups[keep], stretches[keep]
    t_gt = path_length(gt_xyz)
    gt_idx, est_idx = associate(gt_t, est_t, max_diff)
    errors: list[np.ndarray] = []
    t_pred = 0.0
    scales: list[float] = []
    used_stretches = 0
    for group in np.unique(groups[est_idx]) if len(est_idx) else []:
        sel = groups[est_idx] == group
        e_i, g_i = est_idx[sel], gt_idx[sel]
        fit = umeyama(est_xyz[e_i], gt_xyz[g_i], with_scale=(mode == "mono"))
        if fit is None:
            continue
        r, t, s = fit
        aligned = s * est_xyz[e_i] @ r.T + t
        errors.append(np.linalg.norm(aligned - gt_xyz[g_i], axis=1))
        scales.append(s)
        for stretch in np.unique(stretches[e_i]):
            t_pred += path_length(aligned[stretches[e_i] == stretch])
            used_stretches += 1
    used = int(sum(len(e) for e in errors))
    if used == 0:
        _, ratio = trajectory_ratio(0.0, t_gt)
        return TrajectoryScore(0.0, math.nan, math.inf, ratio, 0.0, t_gt, 0, n_given, 0, 0,
                               [], False)
    ate = float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))
    c, ratio = trajectory_ratio(t_pred, t_gt)
    return TrajectoryScore(c, ate, weighted_rmse(ate, c), ratio, t_pred, t_gt, used, n_given,
                           len(scales), used_stretches, scales, True)


def label_tracked_poses(est_t: np.ndarray, state_t: np.ndarray, states: Sequence[str],
                        min_run: int, tolerance_s: float = 1e-4
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(group, stretch) per estimate pose from the per-frame tracker states.

    A pose whose frame is not in a sustained OK stretch (or has no state row) gets
    stretch -1.
    """
    state_t = np.asarray(state_t, np.float64)
    ok = np.array([s == OK_STATE for s in states], dtype=bool)
    stretch_of_frame = sustained_stretches(ok, min_run)
    epoch_of_frame = map_epochs(states)
    est_t = np.asarray(est_t, np.float64)
    if len(state_t) == 0:
        return np.zeros(len(est_t), np.int64), np.full(len(est_t), -1, np.int64)
    pos = np.clip(np.searchsorted(state_t, est_t), 0, len(state_t) - 1)
    prev = np.clip(pos - 1, 0, len(state_t) - 1)
    pos = np.where(np.abs(state_t[prev] - est_t) < np.abs(state_t[pos] - est_t), prev, pos)
    found = np.abs(state_t[pos] - est_t) <= tolerance_s
    stretch = np.where(found, stretch_of_frame[pos], -1)
    return epoch_of_frame[pos], stretch


def light_and_power(levels: np.ndarray, slope: float = DEFAULT_POWER["slope"],
                    intercept: float = DEFAULT_POWER["intercept"]) -> tuple[float, float]:
    """(mean light level μ in [0, 1], mean power P = slope·μ + intercept in watts).

    The power model is linear, so the mean power equals the power at the mean level.
    """
    levels = np.asarray(levels, np.float64)
    if len(levels) == 0 or not np.all(np.isfinite(levels)):
        raise ValueError("light levels must be a non-empty array of finite numbers")
    mu = float(levels.mean())
    return mu, PowerModel(slope, intercept).mean_watts(mu)
