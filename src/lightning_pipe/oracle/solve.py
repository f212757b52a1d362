"""The oracle of one sequence: calibrated energy terms, the exact DP, and what it chose.

Used by the ``oracle`` command and by every tuning trial alike, so the schedule a trial
scores is exactly the one the oracle stage would write with those weights.

**Why calibrate.** The raw score caches have no common scale: the weight-free utility
proxy ``u = 1 − D`` (coverage × stability of features on a grid) sits in [0, 0.1] on the
simulator's rooms and a frame's best and worst level differ by a few thousandths, and the
matching score ``M`` is verified matches over a fixed 500 and tops out near 0.3. Power has
a range of 0.69 (P(0)/P(1) to 1). With raw terms, power is the only term with range, and
the oracle turns the light off whatever the weights' priors (measured: 6–19 % light on the
eval sequences, SLAM never initialised). The paper's R2D2/MASt3R scores do have range.

We therefore map each term to [0, 1] by a robust range fitted on the **training**
sequences only (:func:`fit_calibration`): ``D̃ = clip((u_hi − u) / (u_hi − u_lo), 0, 1)``
and ``M̃ = clip((M − M_lo) / (M_hi − M_lo), 0, 1)``, with lo/hi the ``percentiles`` of the
pooled values over all frames and levels (pairs and level pairs for M). A frame whose best
level reaches the training sequences' good end then costs 0, one at their bad end 1: the
same order as the power term, so λ's found by tuning mean what they say. A percentile
range is a linear map, so the oracle's ranking of *levels within a term* never changes;
only the trade-off between terms does. The hinge at the top end says "more than the
training sequences' typical best buys nothing": the tracker needs enough matches, not all.

**The tracking risk.** A linear M̃ cannot see the tracker's knee (a few verified matches
fewer and the map is lost; :mod:`lightning_pipe.oracle.risk`). With a tracking curve fitted
on the training sweep's SLAM runs and a weight ``w > 0``, the calibrated matching score is
``M̃ − w · risk(M)``: in [−w, 1], and the matching penalty ``λ_M (1 − M̃)`` rises by
``λ_M · w · risk(M)`` where the sweep lost the map at that M. With ``w = 0`` (or no curve)
the calibration is exactly the linear one.

**Trusted levels.** The calibration also carries the levels whose relit frames the training
sequences' real recordings contradicted (:mod:`lightning_pipe.oracle.trust`);
:meth:`EnergyCalibration.energy` prices them out of every schedule, so the oracle, the
tuning trials and the policy's targets all choose among the trusted levels only.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import InputError
from lightning_pipe.oracle.dp import optimal_schedule, schedule_energy
from lightning_pipe.oracle.energy import PowerModel, Weights, energy_terms
from lightning_pipe.oracle.risk import TrackingCurve
from lightning_pipe.oracle.trust import TrustCheck, exclude_levels, level_mask
from lightning_pipe.params import defaults

CALIBRATION_FORMAT = "lightning_pipe.energy_calibration/1"
MIN_RANGE = 1e-6  # a term whose robust range is below this cannot be scaled


@dataclass(frozen=True)
class TermScale:
    """A robust [lo, hi] range of one raw term (utility u = 1 − D, or matching M)."""

    lo: float
    hi: float

    def unit(self, values: np.ndarray) -> np.ndarray:
        """Values mapped to [0, 1]: 0 at ``lo``, 1 at ``hi``, clipped."""
        return np.clip((np.asarray(values, np.float64) - self.lo) / (self.hi - self.lo), 0.0, 1.0)


@dataclass(frozen=True)
class EnergyCalibration:
    utility: TermScale
    matching: TermScale
    percentiles: tuple[float, float]
    sequences: tuple[str, ...]
    tracking: TrackingCurve | None = None  # the training sweep's tracked share against M
    risk_weight: float = 0.0               # w: the tracking risk's weight beside linear M̃
    untrusted: tuple[float, ...] = ()      # levels the oracle may not use (oracle.trust)
    trust_checks: tuple[TrustCheck, ...] = ()  # the evidence behind them (diagnostics)
    trust_tolerance: float | None = None   # None: no check was made

    def __post_init__(self) -> None:
        if not (np.isfinite(self.risk_weight) and self.risk_weight >= 0):
            raise ValueError(f"risk weight must be finite and >= 0, got {self.risk_weight}")
        if self.risk_weight > 0 and self.tracking is None:
            raise ValueError("a tracking-risk weight > 0 needs a tracking curve")
        if not all(np.isfinite(k) and 0.0 <= k <= 1.0 for k in self.untrusted):
            raise ValueError(f"untrusted levels must lie in [0, 1], got {list(self.untrusted)}")

    def energy(self, D: np.ndarray, M: np.ndarray, levels: np.ndarray, weights: Weights,
               power: PowerModel) -> tuple[np.ndarray, np.ndarray]:
        """(unary (T, K), pairwise (T−1, K, K)): the oracle's energy of a raw cache, with the
        untrusted levels priced out. The one energy every schedule is solved and scored in."""
        d_unit, m_unit = self.penalties(D, M)
        return self.terms_energy(d_unit, m_unit, levels, weights, power)

    def terms_energy(self, d_unit: np.ndarray, m_unit: np.ndarray, levels: np.ndarray,
                     weights: Weights, power: PowerModel) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`energy` from terms already calibrated by :meth:`penalties`."""
        unary, pairwise = energy_terms(d_unit, m_unit, levels, weights, power)
        mask = level_mask(levels, self.untrusted)
        if mask.all():
            raise InputError("calibration", f"every level {list(np.round(levels, 6))} is "
                                            "untrusted: the relit frames' check left nothing")
        if mask.any():
            unary = exclude_levels(unary, pairwise, mask)
        return unary, pairwise

    def penalties(self, D: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(D̃ (T, K) in [0, 1], M̃ (T−1, K, K)) from the raw cache's D and M.

        M̃ is in [0, 1]; with a tracking risk it is ``M̃ − w · risk(M)``, in [−w, 1]."""
        d_unit = 1.0 - self.utility.unit(1.0 - np.asarray(D, np.float64))
        m_unit = self.matching.unit(M)
        if self.risk_weight > 0 and self.tracking is not None:
            m_unit = m_unit - self.risk_weight * self.tracking.risk(M)
        return d_unit, m_unit

    def to_json(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "format": CALIBRATION_FORMAT, "utility": asdict(self.utility),
            "matching": asdict(self.matching), "percentiles": list(self.percentiles),
            "sequences": list(self.sequences)}
        if self.tracking is not None:
            data["tracking_risk"] = {"weight": self.risk_weight, **self.tracking.to_json()}
        if self.trust_tolerance is not None:
            data["relit_trust"] = {
                "tolerance": self.trust_tolerance, "untrusted_levels": list(self.untrusted),
                "checks": [asdict(c) for c in self.trust_checks]}
        return data

    @classmethod
    def from_json(cls, data: Mapping[str, Any], source: str = "calibration") -> EnergyCalibration:
        if not isinstance(data, Mapping) or data.get("format") != CALIBRATION_FORMAT:
            raise InputError(source, f"not an energy calibration (format {CALIBRATION_FORMAT})")
        try:
            scales = {}
            for term in ("utility", "matching"):
                lo, hi = float(data[term]["lo"]), float(data[term]["hi"])
                if not (np.isfinite(lo) and np.isfinite(hi) and hi - lo >= MIN_RANGE):
                    raise InputError(source, f"term {term}: degenerate range [{lo}, {hi}]")
                scales[term] = TermScale(lo, hi)
            pct = tuple(float(p) for p in data["percentiles"])
            seqs = tuple(str(s) for s in data["sequences"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(source, f"malformed energy calibration ({exc})") from exc
        if len(pct) != 2:
            raise InputError(source, "percentiles must be [lo, hi]")
        tracking, weight = None, 0.0
        if "tracking_risk" in data:  # absent in a calibration without the risk term
            block = data["tracking_risk"]
            tracking = TrackingCurve.from_json(block, f"{source}: tracking_risk")
            given = block.get("weight") if isinstance(block, Mapping) else None
            if isinstance(given, bool) or not isinstance(given, int | float) \
                    or not np.isfinite(given) or given < 0:
                raise InputError(source, f"tracking_risk.weight must be a finite number >= 0, "
                                         f"got {given!r}")
            weight = float(given)
        untrusted: tuple[float, ...] = ()
        checks: tuple[TrustCheck, ...] = ()
        tolerance = None
        if "relit_trust" in data:  # absent in a calibration without the check
            try:
                block = data["relit_trust"]
                tolerance = float(block["tolerance"])
                untrusted = tuple(float(k) for k in block["untrusted_levels"])
                checks = tuple(TrustCheck(str(c["sequence"]), float(c["level"]),
                                          float(c["optimistic_share"]), int(c["frames"]))
                               for c in block["checks"])
            except (KeyError, TypeError, ValueError) as exc:
                raise InputError(source, f"malformed relit_trust block ({exc})") from exc
            if not all(np.isfinite(k) and 0.0 <= k <= 1.0 for k in untrusted):
                raise InputError(source, f"relit_trust.untrusted_levels must lie in [0, 1], "
                                         f"got {list(untrusted)}")
        return cls(scales["utility"], scales["matching"], (pct[0], pct[1]), seqs,
                   tracking, weight, untrusted, checks, tolerance)


def read_calibration(path: str | Path) -> EnergyCalibration:
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not a readable calibration file ({exc})") from exc
    return EnergyCalibration.from_json(data, str(path))


def fit_calibration(caches: Mapping[str, Any], percentiles: Sequence[float] | None = None
                    ) -> EnergyCalibration:
    """The robust range of each term over the given (training) sequences' caches.

    ``percentiles`` [lo, hi]: None is the schema's ``oracle.calibration.percentiles``.

    ``caches`` maps a sequence name to its score cache (``.D``, ``.M``). A term whose range
    is degenerate (for example every M = 0: nothing ever matched) cannot be scaled: an
    InputError names the sequences and the term instead of a silent all-zero schedule.
    """
    if not caches:
        raise InputError("calibration", "needs at least one training sequence's score cache")
    if percentiles is None:
        percentiles = defaults("oracle.calibration")["percentiles"]
    lo_pct, hi_pct = (float(p) for p in percentiles)
    if not 0.0 <= lo_pct < hi_pct <= 100.0:
        raise InputError("calibration", f"percentiles must satisfy 0 <= lo < hi <= 100, got "
                                        f"{list(percentiles)}")
    names = tuple(caches)
    utility = np.concatenate([1.0 - np.asarray(c.D, np.float64).ravel() for c in caches.values()])
    matching = np.concatenate([np.asarray(c.M, np.float64).ravel() for c in caches.values()])
    scales = {}
    for term, values in (("utility", utility), ("matching", matching)):
        if values.size == 0:
            raise InputError(", ".join(names), f"term {term}: no values to calibrate on")
        lo, hi = (float(v) for v in np.percentile(values, [lo_pct, hi_pct]))
        if hi - lo < MIN_RANGE:
            raise InputError(", ".join(names), f"term {term} has a degenerate range "
                                               f"[{lo:.6g}, {hi:.6g}] on these training "
                                               f"sequences: it cannot be scaled")
        scales[term] = TermScale(lo, hi)
    return EnergyCalibration(scales["utility"], scales["matching"], (lo_pct, hi_pct), names)


@dataclass
class OracleSolution:
    indices: np.ndarray          # (T,) level index per frame
    energy: float
    unary: np.ndarray            # (T, K)
    pairwise: np.ndarray         # (T−1, K, K)
    d_unit: np.ndarray           # (T, K) calibrated utility penalty D̃
    m_unit: np.ndarray           # (T−1, K, K) calibrated matching score M̃

    def terms(self, levels: np.ndarray, power: PowerModel) -> dict[str, np.ndarray]:
        """Per-frame terms of the chosen schedule (the schedule file's diagnostic columns)."""
        t = np.arange(len(self.indices))
        lv = np.asarray(levels, np.float64)
        match_next = np.full(len(t), np.nan)
        smooth_next = np.full(len(t), np.nan)
        if len(t) > 1:
            match_next[:-1] = self.m_unit[t[:-1], self.indices[:-1], self.indices[1:]]
            smooth_next[:-1] = np.abs(lv[self.indices[1:]] - lv[self.indices[:-1]])
        return {"D": self.d_unit[t, self.indices], "P": power.normalised(lv[self.indices]),
                "unary": self.unary[t, self.indices], "match_next": match_next,
                "smooth_next": smooth_next}


def solve_sequence(D: np.ndarray, M: np.ndarray, levels: np.ndarray, weights: Weights,
                   power: PowerModel, calibration: EnergyCalibration,
                   sequence: str = "sequence") -> OracleSolution:
    """The optimal schedule of one sequence under the calibrated energy (exact DP)."""
    d_unit, m_unit = calibration.penalties(D, M)
    check_term_ranges(d_unit, m_unit, sequence)
    unary, pairwise = calibration.terms_energy(d_unit, m_unit, levels, weights, power)
    indices, energy = optimal_schedule(unary, pairwise)
    check = schedule_energy(indices, unary, pairwise)
    if not np.isclose(check, energy, rtol=1e-9, atol=1e-9):
        raise RuntimeError(f"{sequence}: DP energy {energy} != recomputed {check}")
    return OracleSolution(indices, float(energy), unary, pairwise, d_unit, m_unit)


def check_term_ranges(d_unit: np.ndarray, m_unit: np.ndarray, sequence: str) -> None:
    """Refuse a sequence on which a calibrated term is constant (it could not steer)."""
    if d_unit.size and float(np.ptp(d_unit)) < MIN_RANGE:
        raise InputError(sequence, f"term D is constant ({float(d_unit.flat[0]):.3g}) on every "
                                   "frame and level after calibration: its range is degenerate")
    if m_unit.size and float(np.ptp(m_unit)) < MIN_RANGE:
        raise InputError(sequence, f"term M is constant ({float(m_unit.flat[0]):.3g}) on every "
                                   "pair and level after calibration (e.g. nothing ever matched)")


def term_swings(d_unit: np.ndarray, m_unit: np.ndarray, levels: np.ndarray,
                power: PowerModel) -> dict[str, float]:
    """Mean per-frame swing (best minus worst level) of each unweighted energy term.

    For M the swing is over constant-level pairs (k, k), the choice a steady schedule makes.
    Power's swing is the same every frame: P(1) − P(0) normalised.
    """
    p = power.normalised(np.asarray(levels, np.float64))
    diag = np.diagonal(m_unit, axis1=1, axis2=2) if m_unit.size else np.zeros((0, len(levels)))
    return {
        "D": float(np.mean(np.ptp(d_unit, axis=1))) if d_unit.size else 0.0,
        "M": float(np.mean(np.ptp(diag, axis=1))) if diag.size else 0.0,
        "P": float(np.ptp(p)),
    }
