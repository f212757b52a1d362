"""Tune the oracle weights (λ_D, λ_P, λ_S; λ_M fixed to 1) with a seeded TPE study.

The oracle's argmin is unchanged when every weight is scaled by the same factor, so one weight
(λ_M) is held at 1 and the other three are searched on a log scale: a 3-D search instead of a
4-D one with a flat valley. A trial runs the oracle on every *training* sequence with the
trial's weights, feeds each schedule to SLAM once, and scores it; the objective is

    mean over training sequences of min(WRMSE, wrmse_cap)  +  power_weight · mean P(μ)/P(1)

so a lost track (C = 0, WRMSE = ∞) costs the cap and light costs power. Evaluation sequences
never take part. Workers share one SQLite study, so several jobs can run trials at once.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import ConfigError, InputError

log = logging.getLogger(__name__)

DEFAULTS: dict[str, Any] = {
    "trials": 12,            # trials in all (shared by the workers)
    "workers": 2,            # parallel jobs sharing the study
    "seed": 0,
    "startup_trials": 4,     # random trials before TPE starts modelling
    "wrmse_cap": 5.0,        # the cost of a failed or unusable run (metres)
    "power_weight": 0.5,     # objective weight of mean normalised power
    "space": {               # log-uniform bounds of the searched weights (λ_M = 1)
        "lambda_D": [0.1, 200.0],
        "lambda_P": [0.01, 5.0],
        "lambda_S": [0.01, 5.0],
    },
}


def tuning_params(raw: Mapping[str, Any] | None, prefix: str = "tuning.") -> dict[str, Any]:
    """Merge over the defaults and check; a ConfigError names the key."""
    params = {**DEFAULTS, "space": {k: list(v) for k, v in DEFAULTS["space"].items()}}
    for key, value in (raw or {}).items():
        if key not in DEFAULTS:
            raise ConfigError(f"{prefix}{key}", f"unknown key (known: {', '.join(DEFAULTS)})")
        if key == "space":
            for name, bounds in value.items():
                if name not in DEFAULTS["space"]:
                    raise ConfigError(f"{prefix}space.{name}",
                                      "only lambda_D, lambda_P, lambda_S are searched (λ_M = 1)")
                if (not isinstance(bounds, list | tuple) or len(bounds) != 2
                        or not all(isinstance(b, int | float) for b in bounds)
                        or not 0 < bounds[0] < bounds[1]):
                    raise ConfigError(f"{prefix}space.{name}", "must be [low, high], 0 < low < high")
                params["space"][name] = [float(b) for b in bounds]
        else:
            params[key] = value
    for key, lo in (("trials", 1), ("workers", 1), ("startup_trials", 0), ("seed", 0)):
        v = params[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{prefix}{key}", f"must be an integer >= {lo}, got {v!r}")
    for key in ("wrmse_cap", "power_weight"):
        v = params[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
            raise ConfigError(f"{prefix}{key}", f"must be a finite number >= 0, got {v!r}")
    return params


def objective_value(wrmse: Sequence[float], power_norm: Sequence[float], wrmse_cap: float,
                    power_weight: float) -> float:
    """The tuning objective of one trial (lower is better); see the module docstring."""
    if len(wrmse) == 0 or len(wrmse) != len(power_norm):
        raise ValueError("need one WRMSE and one power per training sequence")
    capped = [min(float(w), wrmse_cap) if w is not None and math.isfinite(w) else wrmse_cap
              for w in wrmse]
    return float(np.mean(capped) + power_weight * np.mean(power_norm))


@dataclass(frozen=True)
class TrainingSequence:
    """What a trial needs of one training sequence."""

    name: str
    scores: Path
    decomposition: Path
    gt: Path


@dataclass
class TrialContext:
    sequences: list[TrainingSequence]
    levels: np.ndarray
    power: Mapping[str, float]
    slam: Mapping[str, Any]
    evaluation: Mapping[str, Any]
    vocab: Path | None
    work_dir: Path
    params: Mapping[str, Any]
    _caches: dict[str, Any] = field(default_factory=dict)

    def cache(self, seq: TrainingSequence):
        from lightning_pipe.scores.cache import load_cache

        if seq.name not in self._caches:
            self._caches[seq.name] = load_cache(seq.scores, levels=self.levels)
        return self._caches[seq.name]


def parse_sequence_arg(text: str) -> TrainingSequence:
    """``name=scores.npz,decomposition.parquet,gt.tum`` from the command line."""
    try:
        name, rest = text.split("=", 1)
        scores, decomposition, gt = rest.split(",")
    except ValueError as exc:
        raise ConfigError("tuning.sequences",
                          f"expected name=scores.npz,decomposition.parquet,gt.tum, got {text!r}"
                          ) from exc
    seq = TrainingSequence(name, Path(scores), Path(decomposition), Path(gt))
    for path in (seq.scores, seq.decomposition, seq.gt):
        if not path.is_file():
            raise InputError(path, "does not exist")
    return seq


def weights_of(trial, space: Mapping[str, Sequence[float]]):
    """The trial's weights; λ_M is the fixed unit of the energy."""
    from lightning_pipe.oracle.energy import Weights

    return Weights(
        lambda_D=trial.suggest_float("lambda_D", *space["lambda_D"], log=True),
        lambda_P=trial.suggest_float("lambda_P", *space["lambda_P"], log=True),
        lambda_M=1.0,
        lambda_S=trial.suggest_float("lambda_S", *space["lambda_S"], log=True),
    )


def evaluate_weights(weights, ctx: TrialContext, trial_number: int) -> dict[str, Any]:
    """Oracle → SLAM (one run) → metrics on every training sequence."""
    from lightning_pipe.evaluation.aggregate import score_run
    from lightning_pipe.oracle.dp import optimal_schedule
    from lightning_pipe.oracle.energy import PowerModel, energy_terms
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import Schedule, write_schedule
    from lightning_pipe.slam.runner import run_slam
    from lightning_pipe.slam.sources import open_source

    power = PowerModel.from_mapping(dict(ctx.power))
    per_seq: dict[str, Any] = {}
    for seq in ctx.sequences:
        cache = ctx.cache(seq)
        unary, pairwise = energy_terms(cache.D, cache.M, ctx.levels, weights, power)
        indices, energy = optimal_schedule(unary, pairwise)
        table = DecompositionTable(seq.decomposition)
        if len(table) != len(indices):
            raise InputError(seq.scores, f"holds {len(indices)} frames, the decomposition "
                                         f"{seq.decomposition} has {len(table)}")
        trial_dir = ctx.work_dir / f"trial{trial_number:04d}" / seq.name
        schedule_path = trial_dir / "oracle.parquet"
        write_schedule(schedule_path, Schedule(
            "oracle", table.table.column("frame_index"), table.timestamps_ns, indices,
            ctx.levels, parameters={"weights": weights.to_json(), "trial": trial_number}))
        source = open_source(decomposition=seq.decomposition, schedule=schedule_path)
        run_dir = trial_dir / "run0"
        run_slam(source, run_dir, ctx.slam, repeat=trial_number, vocab=ctx.vocab)
        metrics = score_run(run_dir, seq.gt, ctx.evaluation)
        mean_level = float(np.mean(ctx.levels[indices]))
        per_seq[seq.name] = {
            "C": metrics.get("C"), "ATE": metrics.get("ATE"), "WRMSE": metrics.get("WRMSE"),
            "mean_level": mean_level,
            "power_norm": float(power.normalised(np.array([mean_level]))[0]),
            "energy": float(energy),
        }
        if not ctx.params.get("keep_runs", False):
            shutil.rmtree(trial_dir, ignore_errors=True)
    return per_seq


def open_storage(path: str | Path):
    """The study's storage: a SQLite file, a journal file or an RDB URL (tuning.storage)."""
    from lightning_pipe.tuning.storage import open_storage as open_spec

    return open_spec(path)


def create_study(path: str | Path, name: str) -> None:
    import optuna

    optuna.create_study(study_name=name, storage=open_storage(path), direction="minimize")


def worker_share(n_trials: int, workers: int, worker: int) -> int:
    """Trials of one worker: an even split, the first workers taking the remainder."""
    if not 0 <= worker < workers:
        raise ConfigError("tuning.workers", f"worker {worker} outside 0..{workers - 1}")
    return n_trials // workers + (1 if worker < n_trials % workers else 0)


def run_worker(storage: str, study_name: str, ctx: TrialContext, worker: int,
               n_trials: int) -> int:
    """Run this worker's share of the trials in the shared study; returns trials run."""
    import optuna

    params = ctx.params
    sampler = optuna.samplers.TPESampler(seed=params["seed"] + worker,
                                         n_startup_trials=params["startup_trials"])
    study = optuna.create_study(study_name=study_name, storage=open_storage(storage),
                                direction="minimize", sampler=sampler, load_if_exists=True)

    def objective(trial) -> float:
        weights = weights_of(trial, params["space"])
        per_seq = evaluate_weights(weights, ctx, trial.number)
        value = objective_value([v["WRMSE"] if v["WRMSE"] is not None else math.inf
                                 for v in per_seq.values()],
                                [v["power_norm"] for v in per_seq.values()],
                                params["wrmse_cap"], params["power_weight"])
        trial.set_user_attr("sequences", per_seq)
        trial.set_user_attr("worker", worker)
        log.info("trial %d (worker %d): %s -> %.4f", trial.number, worker,
                 json.dumps(weights.to_json()), value)
        return value

    study.optimize(objective, n_trials=n_trials, gc_after_trial=True)
    return n_trials


def best_weights(storage: str, study_name: str) -> dict[str, Any]:
    """The best trial's weights (λ_M = 1) with its objective and per-sequence metrics."""
    import optuna

    study = optuna.load_study(study_name=study_name, storage=open_storage(storage))
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        raise InputError(storage, f"study {study_name} has no completed trial")
    best = min(complete, key=lambda t: (t.value, t.number))
    return {
        "weights": {"lambda_D": best.params["lambda_D"], "lambda_P": best.params["lambda_P"],
                    "lambda_M": 1.0, "lambda_S": best.params["lambda_S"]},
        "objective": best.value,
        "trial": best.number,
        "trials_complete": len(complete),
        "sequences": best.user_attrs.get("sequences", {}),
        "trials": [{"number": t.number, "value": t.value, **t.params} for t in complete],
    }
