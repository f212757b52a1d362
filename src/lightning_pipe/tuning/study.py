"""Tune the oracle weights (λ_D, λ_P, λ_S; λ_M fixed to 1) with a seeded TPE study.

The oracle's argmin is unchanged when every weight is scaled by the same factor, so one weight
(λ_M) is held at 1 and the other three are searched on a log scale: a 3-D search instead of a
4-D one with a flat valley. A trial solves the oracle (:mod:`lightning_pipe.oracle.solve`,
the very code of the ``oracle`` stage, on the calibrated terms) on every *training*
sequence, runs SLAM ``slam_repeats`` times on each schedule and scores every run as

    cost = ln(min(WRMSE, wrmse_cap)) + lost_weight · (1 − tracked_fraction)

(``cost_scale: log``; ``linear`` drops the logarithm) and the trial's objective is

    mean over training sequences of mean(cost over runs)  +  power_weight · mean P(μ)/P(1)

(``run_aggregate: mean``; ``median`` takes the median over runs instead).

Why these terms: WRMSE is the paper's headline (one Sim(3) alignment of the whole estimate,
C from its path length), so scale collapse and fragmented maps cost through C²; but a capped
WRMSE makes a half-tracked run cost the same as a lost one, and identical inputs spread
0.24–10.3 in WRMSE between runs. The tracked fraction charges lost tracking explicitly and
is far less noisy. Why the mean of the ≥ 3 runs and not their median: the median hides a
schedule that loses the map in one run of three, and such schedules won. In the 80caa01 main
job the study's best trial (λ_P 1.40) lost metal_door_entry's map in one of its three runs
(cost 5.32 against 0.19 and 0.19); trial 1, with nearly its weights and schedules (λ_P 1.45,
the same light within 4 points on every training sequence), lost it in two. The median
ranked trial 0 first (0.215); the mean ranks it eleventh (0.786) and every trial that kept
all nine of its runs ahead of it. The cap bounds what one lost run can cost, so the mean
stays a bounded, robust expected cost: what a robot that runs the schedule pays on average.
The logarithm makes every training sequence count by the relative change of its WRMSE: in
metres, one sequence that sits at the cap (metal_door_entry, 4.4–6.7 m between identical
runs, as it passes its door or not) moved the mean by more than every tracked sequence's
whole range (0.06–0.3 m) and decided the argmin by its luck.

SLAM results are cached by the hash of (decomposition, schedule, SLAM settings, repeat): a
trial whose weights give a schedule that an earlier trial already ran reuses its runs. A
trial records each schedule's frames once for all its repeats (``slam.rendered``): the
capture noise does not depend on the repeat, so the repeats would render identical images.
Evaluation sequences never take part. Workers share one study, so several jobs can run
trials at once.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.params import defaults as schema_defaults

log = logging.getLogger(__name__)

DEFAULTS: dict[str, Any] = schema_defaults("tuning")  # the config schema holds every default


def tuning_params(raw: Mapping[str, Any] | None, prefix: str = "tuning.") -> dict[str, Any]:
    """Merge over the defaults and check; a ConfigError names the key.

    ``storage`` is not a parameter of the trials (the CLI opens the storage it names), so it
    is not in the result.
    """
    params = {**DEFAULTS, "space": {k: list(v) for k, v in DEFAULTS["space"].items()},
              "recheck": dict(DEFAULTS["recheck"])}
    params.pop("storage", None)
    for key, value in (raw or {}).items():
        if key == "storage":
            continue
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
        elif key == "recheck":
            if not isinstance(value, Mapping):
                raise ConfigError(f"{prefix}recheck", "must be a mapping {trials, repeats}")
            for name, v in value.items():
                if name not in DEFAULTS["recheck"]:
                    raise ConfigError(f"{prefix}recheck.{name}", "unknown key (known: "
                                      f"{', '.join(DEFAULTS['recheck'])})")
                lo = 0 if name == "trials" else 1
                if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                    raise ConfigError(f"{prefix}recheck.{name}",
                                      f"must be an integer >= {lo}, got {v!r}")
                params["recheck"][name] = v
        else:
            params[key] = value
    for key, lo in (("trials", 1), ("workers", 1), ("startup_trials", 0), ("seed", 0)):
        v = params[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{prefix}{key}", f"must be an integer >= {lo}, got {v!r}")
    seeds = params["stability_seeds"]
    if not isinstance(seeds, list) or not all(isinstance(v, int) and not isinstance(v, bool)
                                              and v >= 0 for v in seeds):
        raise ConfigError(f"{prefix}stability_seeds", f"must be a list of integers >= 0, "
                                                      f"got {seeds!r}")
    v = params["slam_repeats"]
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(f"{prefix}slam_repeats", f"must be an integer >= 1, got {v!r}")
    if not isinstance(params["slam_one_process"], bool):
        raise ConfigError(f"{prefix}slam_one_process",
                          f"must be true or false, got {params['slam_one_process']!r}")
    if params["run_aggregate"] not in RUN_AGGREGATES:
        raise ConfigError(f"{prefix}run_aggregate", f"must be one of {sorted(RUN_AGGREGATES)}, "
                                                    f"got {params['run_aggregate']!r}")
    if params["cost_scale"] not in ("log", "linear"):
        raise ConfigError(f"{prefix}cost_scale",
                          f"must be log or linear, got {params['cost_scale']!r}")
    for key in ("wrmse_cap", "power_weight", "lost_weight"):
        v = params[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
            raise ConfigError(f"{prefix}{key}", f"must be a finite number >= 0, got {v!r}")
    return params


RUN_AGGREGATES: dict[str, Callable[[Sequence[float]], float]] = {
    "mean": lambda costs: float(np.mean(costs)),
    "median": lambda costs: float(np.median(costs)),
}
"""How a sequence's run costs become its cost in a trial (see the module docstring)."""

WRMSE_FLOOR_M = 1e-3
"""The smallest WRMSE the log cost tells apart (1 mm: far below any run's spread)."""


def run_cost(wrmse: float | None, tracked_fraction: float | None, wrmse_cap: float,
             lost_weight: float, scale: str = "log") -> float:
    """The cost of one SLAM run (see the module docstring); a missing value is the worst.

    ``scale="log"`` charges ln(capped WRMSE), so a sequence's cost moves with the *relative*
    change of its WRMSE; ``"linear"`` charges the capped WRMSE in metres.
    """
    w = wrmse_cap if wrmse is None or not math.isfinite(wrmse) else min(float(wrmse), wrmse_cap)
    f = 0.0 if tracked_fraction is None or not math.isfinite(tracked_fraction) \
        else min(1.0, max(0.0, float(tracked_fraction)))
    if scale == "log":
        w = math.log(max(w, WRMSE_FLOOR_M))
    elif scale != "linear":
        raise ConfigError("tuning.cost_scale", f"must be log or linear, got {scale!r}")
    return w + lost_weight * (1.0 - f)


def objective_value(costs: Sequence[float], power_norm: Sequence[float],
                    power_weight: float) -> float:
    """The tuning objective of one trial (lower is better) from per-sequence costs (each the
    ``run_aggregate`` of its runs' costs)."""
    if len(costs) == 0 or len(costs) != len(power_norm):
        raise ValueError("need one cost and one power per training sequence")
    return float(np.mean(costs) + power_weight * np.mean(power_norm))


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
    calibration: Any = None           # EnergyCalibration (lightning_pipe.oracle.solve)
    run_cache: Path | None = None     # SLAM results by schedule hash (None: no reuse)
    _caches: dict[str, Any] = field(default_factory=dict)
    _shas: dict[str, str] = field(default_factory=dict)
    _vocabulary_sha: str | None = None

    def vocabulary_sha(self) -> str:
        """The vocabulary file's SHA-256 ("" without one), read once."""
        from lightning_pipe.digest import file_sha256

        if self._vocabulary_sha is None:
            self._vocabulary_sha = file_sha256(self.vocab) if self.vocab else ""
        return self._vocabulary_sha

    def decomposition_sha(self, seq: TrainingSequence) -> str:
        return self._sha(seq.decomposition)

    def ground_truth_sha(self, seq: TrainingSequence) -> str:
        return self._sha(seq.gt)

    def _sha(self, path: Path) -> str:
        """A file's SHA-256, read once per context."""
        from lightning_pipe.digest import file_sha256

        if str(path) not in self._shas:
            self._shas[str(path)] = file_sha256(path)
        return self._shas[str(path)]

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


def run_key(decomposition_sha: str, schedule_levels: np.ndarray, slam: Mapping[str, Any],
            evaluation: Mapping[str, Any], repeat: int, vocabulary_sha: str = "",
            ground_truth_sha: str = "", study_seed: int = 0) -> str:
    """The identity of one SLAM run of a schedule (what the run cache is keyed by).

    The schedule enters as its light levels, not its level indices (index 3 is another light
    after a change of ``levels``, and the decomposition does not change with them), and the
    vocabulary by its content (``slam.vocabulary`` and ``slam.vocabulary_path`` are not in
    the SLAM settings a run gets, but they change what it tracks). The cached metrics are
    scored against the ground truth, so its content is in the key too. So is the study's
    seed: a stability seed is an independent study, and serving it the primary study's runs
    of a schedule both happened to try gave the two studies the same SLAM noise there, which
    made them agree more than independent tuning would."""
    import hashlib

    digest = hashlib.sha256()
    digest.update(decomposition_sha.encode())
    digest.update(np.asarray(schedule_levels, np.float64).tobytes())
    digest.update(json.dumps({"slam": dict(slam), "evaluation": dict(evaluation),
                              "repeat": int(repeat), "vocabulary": vocabulary_sha,
                              "ground_truth": ground_truth_sha, "study_seed": int(study_seed)},
                             sort_keys=True, default=str).encode())
    return digest.hexdigest()[:32]


def clear_stale_trials(work_dir: Path, keep_runs: bool) -> list[Path]:
    """Remove the ``trial*`` folders a killed process left in its own work folder.

    A trial removes its folder (rendered frames, runs) when it ends; one killed outright
    (SIGKILL, OOM) leaves it, and trial numbers are never reused, so nothing else would.
    Each work folder belongs to one worker (or one recheck), so whatever is there when it
    starts is a leftover. With ``keep_runs`` the folders are kept on purpose.
    """
    if keep_runs or not work_dir.is_dir():
        return []
    stale = sorted(entry for entry in work_dir.glob("trial*") if entry.is_dir())
    for entry in stale:
        shutil.rmtree(entry, ignore_errors=True)
    return stale


def evaluate_weights(weights, ctx: TrialContext, trial_number: int) -> dict[str, Any]:
    """Oracle → SLAM (``slam_repeats`` runs, cached by schedule) → metrics per training seq."""
    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.evaluation.aggregate import score_run
    from lightning_pipe.oracle.energy import PowerModel
    from lightning_pipe.oracle.solve import solve_sequence
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import Schedule, write_schedule
    from lightning_pipe.slam.runner import render_condition, run_slam_repeats
    from lightning_pipe.slam.sources import open_source

    if ctx.calibration is None:
        raise ConfigError("tuning", "a trial needs the energy calibration")
    power = PowerModel.from_mapping(dict(ctx.power))
    p = ctx.params
    per_seq: dict[str, Any] = {}
    for seq in ctx.sequences:
        cache = ctx.cache(seq)
        solution = solve_sequence(cache.D, cache.M, ctx.levels, weights, power, ctx.calibration,
                                  seq.name)
        indices = solution.indices
        table = DecompositionTable(seq.decomposition)
        if len(table) != len(indices):
            raise InputError(seq.scores, f"holds {len(indices)} frames, the decomposition "
                                         f"{seq.decomposition} has {len(table)}")
        trial_dir = ctx.work_dir / f"trial{trial_number:04d}" / seq.name
        schedule_path = trial_dir / "oracle.parquet"
        slots: list[dict[str, Any] | None] = []
        reused = 0
        missing: list[tuple[int, Path | None]] = []   # (repeat, its run-cache file)
        for repeat in range(p["slam_repeats"]):
            key = run_key(ctx.decomposition_sha(seq), np.asarray(ctx.levels)[indices], ctx.slam,
                          ctx.evaluation, repeat, ctx.vocabulary_sha(),
                          ctx.ground_truth_sha(seq), int(p["seed"]))
            cached = ctx.run_cache / f"{key}.json" if ctx.run_cache is not None else None
            if cached is not None and cached.is_file():
                slots.append(json.loads(cached.read_text()))
                reused += 1
            else:
                slots.append(None)
                missing.append((repeat, cached))
        if missing:   # the repeats see identical frames: render them once
            write_schedule(schedule_path, Schedule(
                "oracle", table.table.column("frame_index"), table.timestamps_ns, indices,
                ctx.levels, parameters={"weights": weights.to_json(), "trial": trial_number}))
            source = open_source(decomposition=seq.decomposition, schedule=schedule_path)
            rendered = trial_dir / "rendered"
            render_condition(source, rendered, ctx.slam)
            run_dirs = [trial_dir / f"run{repeat}" for repeat, _ in missing]
            run_slam_repeats(source, run_dirs, ctx.slam, [r for r, _ in missing],
                             vocab=ctx.vocab, rendered=rendered,
                             one_process=p["slam_one_process"])
            for (repeat, cached), run_dir in zip(missing, run_dirs, strict=True):
                m = score_run(run_dir, seq.gt, ctx.evaluation)
                run = {k: m.get(k) for k in ("C", "ATE", "WRMSE", "tracked_fraction",
                                              "C_per_map", "ATE_per_map")}
                slots[repeat] = run
                if cached is not None:
                    write_text_atomic(cached, json.dumps(run) + "\n")
        runs: list[dict[str, Any]] = [r for r in slots if r is not None]
        assert len(runs) == len(slots)
        costs = [run_cost(r["WRMSE"], r["tracked_fraction"], p["wrmse_cap"], p["lost_weight"],
                          p["cost_scale"]) for r in runs]
        mean_level = float(np.mean(ctx.levels[indices]))

        def median(key: str, runs: list[dict[str, Any]] = runs) -> float | None:
            values = [math.inf if r[key] is None and key == "WRMSE" else r[key] for r in runs]
            values = [v for v in values if v is not None]
            return float(np.median(values)) if values else None

        per_seq[seq.name] = {
            "cost": RUN_AGGREGATES[p["run_aggregate"]](costs), "costs": costs,
            "runs_reused": reused,
            # each run's raw metrics, so the objective can be recomputed under other costs
            "run_metrics": [{k: r.get(k) for k in ("WRMSE", "tracked_fraction")} for r in runs],
            "C": median("C"), "WRMSE": median("WRMSE"), "ATE": median("ATE"),
            "tracked_fraction": median("tracked_fraction"),
            "mean_level": mean_level,
            "power_norm": float(power.normalised(np.array([mean_level]))[0]),
            "energy": float(solution.energy),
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
    """Run what is left of this worker's share of the trials in the shared study.

    Returns the trials run by this call. A worker that was stopped (Snakemake stopped with
    SIGTERM or killed, a session that ended mid-study) is rerun by the workflow with the
    same index: its completed trials stay in the study and count towards its share, and a
    trial it left RUNNING is marked FAIL (no other process holds that index), so the study
    ends with exactly ``tuning.trials`` completed trials however often it was resumed.
    """
    import optuna

    from lightning_pipe.tuning.storage import worker_seed

    params = ctx.params
    sampler = optuna.samplers.TPESampler(seed=worker_seed(params["seed"], worker),
                                         n_startup_trials=params["startup_trials"])
    study = optuna.create_study(study_name=study_name, storage=open_storage(storage),
                                direction="minimize", sampler=sampler, load_if_exists=True)
    remaining = trials_left(study, worker, n_trials)

    def objective(trial) -> float:
        trial.set_user_attr("worker", worker)  # first: an interrupted trial is still ours
        weights = weights_of(trial, params["space"])
        per_seq = evaluate_weights(weights, ctx, trial.number)
        value = objective_value([v["cost"] for v in per_seq.values()],
                                [v["power_norm"] for v in per_seq.values()],
                                params["power_weight"])
        trial.set_user_attr("sequences", per_seq)
        log.info("trial %d (worker %d): %s -> %.4f", trial.number, worker,
                 json.dumps(weights.to_json()), value)
        return value

    if remaining:
        study.optimize(objective, n_trials=remaining, gc_after_trial=True)
    return remaining


def trials_left(study: Any, worker: int, n_trials: int) -> int:
    """This worker's share minus its completed trials; its stale RUNNING trials become FAIL."""
    import optuna

    state = optuna.trial.TrialState
    mine = [t for t in study.get_trials(deepcopy=False) if t.user_attrs.get("worker") == worker]
    for stale in (t for t in mine if t.state == state.RUNNING):
        study.tell(stale.number, state=state.FAIL)
        log.warning("worker %d: trial %d was left running by a stopped worker; marked FAIL",
                    worker, stale.number)
    done = sum(t.state == state.COMPLETE for t in mine)
    if done:
        log.info("worker %d: %d of its %d trials already complete (resumed)", worker,
                 min(done, n_trials), n_trials)
    return max(0, n_trials - done)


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
        "trials": [{"number": t.number, "value": t.value, **t.params,
                    "costs": {name: v.get("cost") for name, v in
                              (t.user_attrs.get("sequences") or {}).items()},
                    "power_norm": {name: v.get("power_norm") for name, v in
                                   (t.user_attrs.get("sequences") or {}).items()}}
                   for t in sorted(complete, key=lambda t: t.number)],
    }


def recheck_best(best: Mapping[str, Any], ctx: TrialContext) -> dict[str, Any]:
    """Choose among the study's ``recheck.trials`` best trials after more SLAM runs.

    Why: a trial's objective aggregates a few SLAM runs per sequence, and the study
    keeps the minimum of many such noisy values: the winner is, on average, luckier than it
    is good. Each of the top trials runs ``slam_repeats + recheck.repeats`` times per training
    sequence (its first ``slam_repeats`` runs come from the run cache), and the lowest
    objective over all those runs wins. The study's own best stays on record.
    """
    from dataclasses import replace

    from lightning_pipe.oracle.energy import Weights

    p = ctx.params
    top = sorted(best["trials"], key=lambda t: (t["value"], t["number"]))[:p["recheck"]["trials"]]
    more = replace(ctx, params={**p, "slam_repeats": p["slam_repeats"] + p["recheck"]["repeats"]})
    rows = []
    for t in top:
        weights = Weights(lambda_D=t["lambda_D"], lambda_P=t["lambda_P"], lambda_M=1.0,
                          lambda_S=t["lambda_S"])
        per_seq = evaluate_weights(weights, more, t["number"])
        value = objective_value([v["cost"] for v in per_seq.values()],
                                [v["power_norm"] for v in per_seq.values()], p["power_weight"])
        rows.append({"trial": t["number"], "study_value": t["value"], "value": value,
                     "weights": weights.to_json(), "sequences": per_seq})
        log.info("recheck trial %d: study %.4f -> %.4f over %d runs per sequence", t["number"],
                 t["value"], value, more.params["slam_repeats"])
    chosen = min(rows, key=lambda r: (r["value"], r["trial"]))
    return {**best, "weights": chosen["weights"], "objective": chosen["value"],
            "trial": chosen["trial"], "sequences": chosen["sequences"],
            "selected_by": f"recheck of the {len(rows)} best trials with "
                           f"{more.params['slam_repeats']} SLAM runs per sequence",
            "study_best": {"trial": best["trial"], "objective": best["objective"]},
            "recheck": [{k: v for k, v in r.items() if k != "sequences"} for r in rows]}


def convergence(trials: Sequence[Mapping[str, Any]]) -> list[tuple[int, float, float]]:
    """(trial number, value, best value so far) in trial order."""
    out: list[tuple[int, float, float]] = []
    best = math.inf
    for t in sorted(trials, key=lambda t: t["number"]):
        best = min(best, float(t["value"]))
        out.append((int(t["number"]), float(t["value"]), best))
    return out


def leave_one_out(trials: Sequence[Mapping[str, Any]], power_weight: float
                  ) -> list[dict[str, Any]]:
    """Do the weights transfer? For each training sequence s: the trial that is best on the
    *other* sequences, its cost on s, against the best cost any trial reached on s (the
    regret is what choosing without s cost on s)."""
    names = sorted({n for t in trials for n in (t.get("costs") or {})})
    rows = []
    for held in names:
        usable = [t for t in trials if all((t.get("costs") or {}).get(n) is not None
                                           for n in names)]
        if len(names) < 2 or not usable:
            continue

        def others(t: Mapping[str, Any], held: str = held) -> float:
            rest = [n for n in names if n != held]
            return float(np.mean([t["costs"][n] + power_weight * t["power_norm"][n]
                                  for n in rest]))

        def own(t: Mapping[str, Any], held: str = held) -> float:
            return float(t["costs"][held] + power_weight * t["power_norm"][held])

        chosen = min(usable, key=lambda t: (others(t), t["number"]))
        oracle_best = min(usable, key=lambda t: (own(t), t["number"]))
        rows.append({"held_out": held, "chosen_trial": chosen["number"],
                     "held_out_cost": own(chosen), "best_trial_on_held_out": oracle_best["number"],
                     "best_cost_on_held_out": own(oracle_best),
                     "regret": own(chosen) - own(oracle_best)})
    return rows
