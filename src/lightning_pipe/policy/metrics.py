"""How close the policy comes to the oracle on held-out sequences.

Per frame (the replayed schedule against the oracle's): accuracy, mean |k - k*| and the
share within one level step. Per sequence: the oracle's own energy E(k_1:T) of both
schedules (same scores, same tuned weights), so "how much worse than optimal" is measured
in the objective the oracle optimises, plus mean light and power. Teacher-forced tuple
accuracy per stride (the policy fed the oracle's previous level) separates perception
errors from errors that compound during a rollout.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lightning_pipe.power import PowerModel


def agreement(policy_index: np.ndarray, oracle_index: np.ndarray, levels: Sequence[float]
              ) -> dict[str, float]:
    """Frame-wise agreement of two level-index schedules of equal length."""
    p = np.asarray(policy_index, dtype=np.int64)
    o = np.asarray(oracle_index, dtype=np.int64)
    if p.shape != o.shape or p.ndim != 1 or len(p) == 0:
        raise ValueError(f"need two non-empty schedules of equal length, got {p.shape}, {o.shape}")
    lv = np.asarray(levels, dtype=np.float64)
    steps = np.abs(p - o)
    return {
        "frames": len(p),
        "accuracy": float(np.mean(steps == 0)),
        "within_one_level": float(np.mean(steps <= 1)),
        "mean_abs_level_error": float(np.mean(np.abs(lv[p] - lv[o]))),
        "mean_abs_index_error": float(np.mean(steps)),
    }


def light_use(level_index: np.ndarray, levels: Sequence[float], power: Mapping[str, float]
              ) -> dict[str, float]:
    """Mean light (percent) and mean power (W) of :class:`~lightning_pipe.power.PowerModel`."""
    k = np.asarray(levels, dtype=np.float64)[np.asarray(level_index, dtype=np.int64)]
    mean = float(k.mean())
    return {"mean_light_percent": 100.0 * mean,
            "power_w": PowerModel.from_mapping(power).mean_watts(mean)}


def energy_comparison(policy_energy: float, oracle_energy: float) -> dict[str, float]:
    """The policy's energy relative to the oracle's (the oracle is the minimum: ratio >= 1)."""
    return {"policy": policy_energy, "oracle": oracle_energy,
            "excess": policy_energy - oracle_energy,
            "ratio": policy_energy / oracle_energy if oracle_energy else float("nan")}


def per_stride_accuracy(stride: np.ndarray, correct: np.ndarray) -> dict[str, Any]:
    """Teacher-forced accuracy by stride Δ and overall; stride 0 marks a tuple without a
    stride (``policy.observations: every_level``), counted overall only."""
    stride = np.asarray(stride)
    correct = np.asarray(correct, dtype=bool)
    out: dict[str, Any] = {"all": float(correct.mean()) if len(correct) else float("nan"),
                           "tuples": len(correct)}
    out["by_stride"] = {str(int(d)): float(correct[stride == d].mean())
                        for d in np.unique(stride) if d > 0}
    return out
