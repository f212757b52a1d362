"""Which light levels the relit frames can be trusted at, checked against real recordings.

**Why.** Every level the oracle weighs is a CLID relighting of the 50 % capture. Where the
relit frame is kinder to the tracker than what the camera really records at that level, the
oracle finds the frames where turning the light down looks free, and a schedule that tracks
on relit frames loses the map when the robot records it (the 6aef536 job: darklab and
tunnel_in, at the very frames where the oracle sat at 0–10 %; ``docs/oracle.md``, "Where a
relit schedule breaks when it is recorded"). The training sequences carry the evidence: their
reference recordings (0 % and 100 %) are real captures of the same path, and the DAG already
runs SLAM on them and on the relit constant schedule at the same level.

A frame is *optimistic* at level k when the relit runs track it in at least ``relit_tracked``
of their runs and the recorded runs in at most ``recorded_tracked`` (with five runs each: at
least 3 against at most 1). A reference level whose optimistic share exceeds ``tolerance`` on
any training sequence is untrusted, and so is every level beyond it, away from the capture
level (a relit frame gets less faithful the farther it is relit; measured: on the training
sequences relit 10–30 % are not kinder than recorded ones, relit 0 % is on darklab). Levels
between the capture and the nearest failing reference stay trusted without a recording of
their own; nothing is claimed for them beyond that.

The oracle then never picks an untrusted level: :func:`exclusion_cost` adds to their unary
cost more than any schedule could save by visiting them, so the exact DP is the DP over the
trusted levels alone, and every user of the energy (the oracle, each tuning trial, the
policy's regret targets, the ILC energy column) sees the same constraint.

Pure numpy: the runs' ``states.csv`` are read by the caller.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrustCheck:
    """One training sequence at one reference level: the share of optimistic frames."""

    sequence: str
    level: float
    optimistic_share: float
    frames: int


def optimistic_share(relit: np.ndarray, recorded: np.ndarray, relit_tracked: float,
                     recorded_tracked: float) -> float:
    """Share of frames the relit runs track and the recorded runs lose.

    ``relit`` and ``recorded`` are per-frame tracked shares over their runs (same frames);
    a frame counts when ``relit >= relit_tracked`` and ``recorded <= recorded_tracked``.
    """
    a = np.asarray(relit, np.float64)
    b = np.asarray(recorded, np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"relit {a.shape} and recorded {b.shape} must be the same frames")
    if a.size == 0:
        raise ValueError("no frames to compare")
    return float(np.mean((a >= relit_tracked) & (b <= recorded_tracked)))


def untrusted_levels(levels: Sequence[float], capture_level: float,
                     checks: Sequence[TrustCheck], tolerance: float) -> tuple[float, ...]:
    """The levels the oracle may not use, from the reference checks (sorted ascending).

    Below the capture level, every level at or below the highest failing reference is
    untrusted; above it, every level at or above the lowest failing one. A reference at the
    capture level is the capture itself and cannot fail.
    """
    lv = sorted(float(k) for k in levels)
    failing = {c.level for c in checks if c.optimistic_share > tolerance}
    below = [k for k in failing if k < capture_level - 1e-9]
    above = [k for k in failing if k > capture_level + 1e-9]
    out = set()
    if below:
        out |= {k for k in lv if k <= max(below) + 1e-9}
    if above:
        out |= {k for k in lv if k >= min(above) - 1e-9}
    return tuple(sorted(out))


def level_mask(levels: np.ndarray, untrusted: Sequence[float]) -> np.ndarray:
    """(K,) bool: True where ``levels`` holds one of the ``untrusted`` levels."""
    lv = np.asarray(levels, np.float64)
    mask = np.zeros(lv.shape, bool)
    for k in untrusted:
        mask |= np.isclose(lv, k, atol=1e-6)
    return mask


def exclusion_cost(unary: np.ndarray, pairwise: np.ndarray) -> float:
    """A unary cost that no optimal schedule pays, for this chain's energy.

    Swapping one visit of an excluded level for any other level changes the unary term by
    at most ``ptp(U)`` and the two pairwise terms around it by at most ``ptp(V)`` each, so a
    cost above ``ptp(U) + 2·ptp(V)`` makes every such swap strictly cheaper: the optimum
    visits no excluded level while any level is allowed. Finite, so every energy stays a
    number (the policy's regret targets and the ILC energy column need one).
    """
    u = float(np.ptp(unary)) if unary.size else 0.0
    v = float(np.ptp(pairwise)) if pairwise.size else 0.0
    return 1.0 + u + 2.0 * v


def exclude_levels(unary: np.ndarray, pairwise: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``unary`` with :func:`exclusion_cost` added at the masked levels (a new array)."""
    m = np.asarray(mask, bool)
    if m.shape != (unary.shape[1],):
        raise ValueError(f"level mask {m.shape} does not match {unary.shape[1]} levels")
    if m.all():
        raise ValueError("every level is excluded: nothing left to schedule")
    out = np.array(unary, np.float64, copy=True)
    if m.any():
        out[:, m] += exclusion_cost(unary, pairwise)
    return out


def checks_from_runs(tracked: Mapping[tuple[str, float], tuple[np.ndarray, np.ndarray]],
                     relit_tracked: float, recorded_tracked: float) -> list[TrustCheck]:
    """One :class:`TrustCheck` per (sequence, level) from its (relit, recorded) tracked shares."""
    return [TrustCheck(seq, float(level),
                       optimistic_share(relit, recorded, relit_tracked, recorded_tracked),
                       int(np.asarray(relit).size))
            for (seq, level), (relit, recorded) in sorted(tracked.items())]
