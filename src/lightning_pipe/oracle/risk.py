"""The tracking risk that the matching score implies, fitted on the training sweep's SLAM runs.

**Why.** The calibrated matching term ``M̃`` is linear in M (verified matches to the next
frame over 500) up to the training sequences' 95th percentile. SLAM is not linear in M:
below some number of matches the tracker loses the map, above it more matches buy accuracy
at a much lower rate. Measured on the paper config's runs (``bench/tracking_knee.py``), the
share of frames tracked is 0.31 below M = 0.01, 0.74 at 0.01–0.02 and ≥ 0.95 from 0.03 on,
on the training and the evaluation sequences alike. A linear term prices the step from 5 to
20 matches like the step from 100 to 115, so where the only lit levels that track sit at
the knee (dark_hall_eval's start: M(100 %) = 0.03–0.046), the power saved by turning the
light off outweighs the matching term, the oracle goes dark and SLAM loses the map.

The risk term prices that knee: ``risk(M) = 1 − p(M) / p_max``, with p the tracked share
of the **training** sequences' constant-level relit runs, per M bin, made non-decreasing (a
bin that dips by chance must not reward fewer matches) and linear between bin midpoints. It
is 0 where the sweep tracks best and approaches the lost share where it lost the map. The
calibration subtracts ``w · risk(M)`` from ``M̃`` (:mod:`lightning_pipe.oracle.solve`), so
the matching penalty ``λ_M (1 − M̃)`` grows by ``λ_M · w · risk`` and every user of the
calibrated terms (the oracle, each tuning trial, the policy's targets, the energy-terms
table) sees the same energy.

Pure numpy: the runs' ``states.csv`` are read by the caller.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lightning_pipe.errors import InputError
from lightning_pipe.evaluation.metrics import OK_STATE, sustained_stretches


@dataclass(frozen=True)
class TrackingCurve:
    """Tracked share p against the matching score M, non-decreasing, from the training sweep."""

    matching: tuple[float, ...]  # M at each bin's midpoint (increasing)
    tracked: tuple[float, ...]   # running maximum of the bins' tracked shares
    samples: tuple[int, ...]     # frame-level samples per bin (what the share rests on)

    def __post_init__(self) -> None:
        m = np.asarray(self.matching, np.float64)
        p = np.asarray(self.tracked, np.float64)
        if m.size == 0 or m.shape != p.shape or len(self.samples) != m.size:
            raise ValueError("a tracking curve needs one M, share and count per bin")
        if not (np.all(np.isfinite(m)) and np.all(np.diff(m) > 0)):
            raise ValueError("the curve's M must be finite and strictly increasing")
        if not (np.all((p >= 0) & (p <= 1)) and np.all(np.diff(p) >= 0)):
            raise ValueError("the curve's tracked shares must lie in [0, 1] and not decrease")
        if p[-1] <= 0:
            raise ValueError("the training sweep never tracked: the tracking risk is undefined")

    def risk(self, m_values: np.ndarray) -> np.ndarray:
        """``1 − p(M) / p_max`` in [0, 1], the same shape as ``m_values`` (float64)."""
        m = np.asarray(m_values, np.float64)
        p = np.interp(m, np.asarray(self.matching), np.asarray(self.tracked))
        out: np.ndarray = 1.0 - p / self.tracked[-1]
        return out

    def to_json(self) -> dict[str, list[Any]]:
        return {"matching": list(self.matching), "tracked": list(self.tracked),
                "samples": list(self.samples)}

    @classmethod
    def from_json(cls, data: Any, source: str = "tracking curve") -> TrackingCurve:
        try:
            return cls(tuple(float(v) for v in data["matching"]),
                       tuple(float(v) for v in data["tracked"]),
                       tuple(int(v) for v in data["samples"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(source, f"malformed tracking curve ({exc})") from exc


def tracked_per_frame(runs: Sequence[Sequence[str]], frames: int, min_run: int) -> np.ndarray:
    """Per frame 0..frames−1, the share of runs in sustained tracking.

    Each run is its states in frame order (a run's ``states.csv`` has one row per frame fed,
    in order). A frame counts as tracked as the evaluation counts it: inside a stretch of at
    least ``min_run`` OK frames (``evaluation.min_run``), so the isolated OK frames a tracker
    reports right after a reset do not count. Frames a run never reported (it stopped early)
    count as lost; states beyond ``frames`` are ignored.
    """
    if not runs:
        raise ValueError("no runs to count tracked frames in")
    ok = np.zeros((len(runs), frames))
    for i, states in enumerate(runs):
        flags = sustained_stretches(np.array([s == OK_STATE for s in states[:frames]], bool),
                                    min_run) >= 0
        ok[i, :len(flags)] = flags
    out: np.ndarray = ok.mean(axis=0)
    return out


def bin_tracked_share(m_values: np.ndarray, tracked: np.ndarray, edges: Sequence[float]
                      ) -> list[tuple[float, float, int, float]]:
    """(lo, hi, samples, mean tracked share) per M bin ``(lo, hi]`` (the first bin ``[lo, hi]``);
    bins without samples are left out."""
    m = np.asarray(m_values, np.float64)
    share = np.asarray(tracked, np.float64)
    if m.shape != share.shape:
        raise ValueError(f"M {m.shape} and tracked {share.shape} differ in shape")
    if len(edges) < 2 or np.any(np.diff(np.asarray(edges, np.float64)) <= 0):
        raise ValueError(f"bin edges must be at least two increasing values, got {list(edges)}")
    rows = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        inside = (m >= lo) & (m <= hi) if i == 0 else (m > lo) & (m <= hi)
        if inside.any():
            rows.append((float(lo), float(hi), int(inside.sum()), float(share[inside].mean())))
    return rows


def fit_tracking_curve(m_values: np.ndarray, tracked: np.ndarray, edges: Sequence[float],
                       source: str = "training sweep") -> TrackingCurve:
    """The tracking curve of pooled (M(k, k) of pair (t, t+1), tracked share at t) samples."""
    rows = bin_tracked_share(m_values, tracked, edges)
    if not rows:
        raise InputError(source, "no M values inside the tracking-risk bins: nothing to fit")
    shares = np.maximum.accumulate(np.array([share for *_, share in rows]))
    if shares[-1] <= 0:
        raise InputError(source, "the sweep never tracked a frame: the tracking risk is "
                                 "undefined (set oracle.calibration.tracking_risk.weight: 0)")
    return TrackingCurve(tuple((lo + hi) / 2 for lo, hi, _, _ in rows),
                         tuple(float(s) for s in shares), tuple(n for _, _, n, _ in rows))


def sweep_samples(M: np.ndarray, levels: np.ndarray,
                  runs_by_level: Mapping[float, Sequence[Sequence[str]]],
                  source: str = "sequence", *, min_run: int) -> tuple[np.ndarray, np.ndarray]:
    """(M(k, k) of each pair (t, t+1), tracked share at t) over one sequence's constant levels
    (tracked as :func:`tracked_per_frame` counts it, in stretches of ``min_run``).

    ``runs_by_level`` maps a light level to that constant level's runs; a level that is not
    one of the cache's ``levels`` is an error naming ``source``.
    """
    M = np.asarray(M, np.float64)
    lv = np.asarray(levels, np.float64)
    m_values, tracked = [], []
    for level, runs in runs_by_level.items():
        match = np.flatnonzero(np.isclose(lv, level, atol=1e-6))
        if match.size != 1:
            raise InputError(source, f"sweep level {level:g} is not one of the score cache's "
                                     f"levels {[round(float(v), 6) for v in lv]}")
        k = int(match[0])
        m_values.append(M[:, k, k])
        tracked.append(tracked_per_frame(runs, M.shape[0], min_run))
    if not m_values:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(m_values), np.concatenate(tracked)
