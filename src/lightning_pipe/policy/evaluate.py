"""Policy evaluation on one held-out sequence: agreement, energy, light use -> one JSON dict."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.oracle.energy import PowerModel, Weights, schedule_energy_from_scores
from lightning_pipe.oracle.solve import EnergyCalibration
from lightning_pipe.policy.metrics import (
    agreement,
    energy_comparison,
    light_use,
    per_stride_accuracy,
)
from lightning_pipe.policy.params import PolicyParams
from lightning_pipe.schedules import read_schedule
from lightning_pipe.scores.cache import load_cache

log = logging.getLogger(__name__)


def teacher_forced(tuples_path: str | Path, model_path: str | Path, params: PolicyParams
                   ) -> dict[str, Any]:
    """Accuracy on held-out tuples, each decided from the oracle's previous level."""
    import torch

    from lightning_pipe.policy.checkpoint import load_policy
    from lightning_pipe.policy.data import TupleTable, parse_strides

    model, _ = load_policy(model_path, params)
    tuples = TupleTable(tuples_path, params)
    correct = []
    with torch.inference_mode():
        for batch in tuples.iter_batches(64):
            logits = model(torch.from_numpy(batch["image"]).permute(0, 3, 1, 2),
                           torch.from_numpy(batch["previous_level"].astype(np.float32)))
            correct.append(logits.argmax(1).numpy() == batch["target_index"])
    # Expand each observation into the stride tuples it stands for; an every_level row has
    # no stride and stands for itself (stride 0: counted overall, in no stride's entry).
    strides = [parse_strides(s) or (0,) for s in tuples.table.column("strides")]
    hit = np.concatenate(correct)
    return per_stride_accuracy(np.array([d for s in strides for d in s]),
                               np.repeat(hit, [len(s) for s in strides]))


def evaluate_policy(params: PolicyParams, policy_schedule: str | Path,
                    oracle_schedule: str | Path, scores_path: str | Path,
                    weights: Weights, power: PowerModel,
                    tuples: str | Path | None = None, model: str | Path | None = None
                    ) -> dict[str, Any]:
    """Everything about one held-out sequence; all inputs are checked before any work.

    ``weights``/``power``: the oracle's energy (the tuned weights the oracle schedule was
    computed with), so both schedules are scored by the objective the oracle minimises.
    """
    if (tuples is None) != (model is None):
        raise ConfigError("--tuples/--model", "teacher-forced accuracy needs both")
    policy = read_schedule(policy_schedule, params.levels)
    oracle = read_schedule(oracle_schedule, params.levels)
    if len(policy) != len(oracle) or not np.array_equal(policy.frame_index, oracle.frame_index):
        raise InputError(policy_schedule, f"covers {len(policy)} frames, the oracle schedule "
                                          f"{oracle_schedule} {len(oracle)} (or other frames)")
    cache = load_cache(scores_path, len(oracle), np.asarray(params.levels, np.float32))
    scores = {"D": cache.D, "M": cache.M}
    levels = np.asarray(params.levels, dtype=np.float32)
    # The oracle minimised the calibrated terms; its schedule file carries the calibration.
    stored = oracle.parameters.get("calibration")
    calibration = EnergyCalibration.from_json(stored, str(oracle_schedule)) if stored else None
    power_json = power.to_json()
    report: dict[str, Any] = {
        "frames": len(policy),
        "agreement": agreement(policy.level_index, oracle.level_index, params.levels),
        "light": {"policy": light_use(policy.level_index, params.levels, power_json),
                  "oracle": light_use(oracle.level_index, params.levels, power_json)},
        "energy": energy_comparison(
            schedule_energy_from_scores(scores, policy.level_index, levels, weights, power,
                                        calibration),
            schedule_energy_from_scores(scores, oracle.level_index, levels, weights, power,
                                        calibration)),
        "weights": weights.to_json(), "power": power_json,
        "inputs": {"policy_schedule": str(policy_schedule), "oracle_schedule": str(oracle_schedule),
                   "scores": str(scores_path)},
    }
    if tuples is not None and model is not None:
        report["teacher_forced"] = teacher_forced(tuples, model, params)
    log.info("%s: accuracy %.3f, mean |k-k*| %.3f, energy ratio %.3f",
             Path(policy_schedule).parent.name, report["agreement"]["accuracy"],
             report["agreement"]["mean_abs_level_error"], report["energy"]["ratio"])
    return report
