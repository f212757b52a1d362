"""``tune-worker`` (run trials in a shared study) and ``tune-best`` (write the tuned weights)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lightning_pipe.params import parse_json_object


def _study_of(args: argparse.Namespace) -> tuple[str, str]:
    """(storage, study name) from --study-file (written by tune-init) or the flags."""
    from lightning_pipe.errors import InputError

    if not args.study_file:
        return args.storage, args.study
    try:
        info = json.loads(Path(args.study_file).read_text(encoding="utf-8"))
        storage, study = info["storage"], info["study"]
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise InputError(args.study_file, f"not a study file written by tune-init ({exc})") from exc
    if not isinstance(storage, str) or not isinstance(study, str):
        raise InputError(args.study_file, "not a study file written by tune-init ('storage' and "
                                          "'study' must be strings)")
    return storage, study


def _tuning_raw(args: argparse.Namespace) -> tuple[dict, str | None]:
    """The tuning params without ``storage`` (which the study code does not know) and it."""
    raw = dict(parse_json_object(args.params, "tuning") or {})
    return raw, raw.pop("storage", None) or None  # the schema's "" means: the SQLite file


def cmd_init(args: argparse.Namespace) -> int:
    """A fresh, uniquely named study: reruns never mix trials of earlier runs.

    The storage is config ``tuning.storage`` when set (journal file or RDB URL, for workers on
    several nodes), else ``--storage``; the study file records it for the workers.
    """
    import hashlib
    import time

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.tuning.storage import record_sampler, storage_kind
    from lightning_pipe.tuning.study import create_study, tuning_params

    raw, spec = _tuning_raw(args)
    params = tuning_params(raw)
    storage = spec if spec is not None else args.storage
    storage_kind(storage)  # a bad storage string fails here, before anything is created
    digest = hashlib.sha256((json.dumps(params, sort_keys=True) + str(time.time_ns())).encode())
    name = f"oracle-weights-{time.strftime('%Y%m%dT%H%M%S')}-{digest.hexdigest()[:8]}"
    create_study(storage, name)
    sampler = record_sampler(storage, name, params)
    # ``recheck`` is tune-best's (the workflow does not pass it here, so that changing it
    # does not start the study again): the study file records the trials' parameters only.
    recorded = {k: v for k, v in params.items() if k != "recheck"}
    write_text_atomic(args.out, json.dumps({"storage": storage, "study": name,
                                            "params": recorded, "sampler": sampler},
                                           indent=2) + "\n")
    return 0


def cmd_weights_file(args: argparse.Namespace) -> int:
    """Hand-fixed weights (config oracle.weights) in the tuned file's format."""
    import yaml

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.oracle.energy import Weights

    weights = Weights.from_mapping(parse_json_object(args.weights, "oracle.weights"), key="oracle.weights")
    write_text_atomic(args.out, yaml.safe_dump({"weights": weights.to_json(),
                                                "source": "config oracle.weights"}))
    return 0


def _trial_context(args: argparse.Namespace, params: dict):
    """The trials' context (sequences, SLAM and evaluation settings, caches) from the flags;
    its work folder is cleared of what a killed run left there."""
    import numpy as np

    from lightning_pipe.evaluation.aggregate import eval_params
    from lightning_pipe.oracle.solve import read_calibration
    from lightning_pipe.slam.settings import slam_params
    from lightning_pipe.tuning.study import TrialContext, clear_stale_trials, parse_sequence_arg

    levels = np.asarray(json.loads(args.levels), np.float64)
    sequences = [parse_sequence_arg(s) for s in args.sequence]
    clear_stale_trials(Path(args.work_dir), bool(params.get("keep_runs", False)))
    return TrialContext(sequences, levels, parse_json_object(args.power, "power"),
                        slam_params(parse_json_object(args.slam_params, "slam")),
                        eval_params(parse_json_object(args.eval_params, "evaluation")),
                        Path(args.vocab) if args.vocab else None,
                        Path(args.work_dir), params, read_calibration(args.calibration),
                        Path(args.run_cache) if args.run_cache else None)


def cmd_worker(args: argparse.Namespace) -> int:
    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.tuning.study import run_worker, tuning_params, worker_share

    params = tuning_params(_tuning_raw(args)[0])
    ctx = _trial_context(args, params)
    n = worker_share(params["trials"], params["workers"], args.worker)
    storage, study = _study_of(args)
    ran = run_worker(storage, study, ctx, args.worker, n) if n else 0
    write_text_atomic(args.out, json.dumps({"worker": args.worker, "trials": ran,
                                            "study": study}) + "\n")
    return 0


def cmd_best(args: argparse.Namespace) -> int:
    """The best trial's weights; with ``tuning.recheck.trials`` > 0, the best of the study's
    top trials after each ran ``recheck.repeats`` more SLAM runs per training sequence."""
    import yaml

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.errors import ConfigError
    from lightning_pipe.tuning.study import best_weights, recheck_best, tuning_params

    params = tuning_params(_tuning_raw(args)[0])
    storage, study = _study_of(args)
    best = best_weights(storage, study)
    if params["recheck"]["trials"] > 0:
        missing = [f"--{n.replace('_', '-')}" for n in ("sequence", "levels", "work_dir",
                                                         "calibration")
                   if getattr(args, n) is None]
        if missing:
            raise ConfigError("tuning.recheck", f"rechecking trials needs {', '.join(missing)}")
        best = recheck_best(best, _trial_context(args, params))
    write_text_atomic(args.out, yaml.safe_dump(best, sort_keys=False))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """Convergence plot, leave-one-sequence-out check and the seeds' weights and schedules."""
    import os
    import tempfile

    import numpy as np
    import pandas as pd
    import yaml

    from lightning_pipe.errors import InputError
    from lightning_pipe.oracle.energy import PowerModel, Weights
    from lightning_pipe.oracle.solve import read_calibration, solve_sequence
    from lightning_pipe.scores.cache import load_cache
    from lightning_pipe.tables import write_table
    from lightning_pipe.tuning.study import convergence, leave_one_out, tuning_params

    params = tuning_params(parse_json_object(args.params, "tuning"))
    levels = np.asarray(json.loads(args.levels), np.float64)
    power = PowerModel.from_mapping(parse_json_object(args.power, "power"))
    calibration = read_calibration(args.calibration)
    bests = []
    for path in args.best:
        try:
            bests.append(yaml.safe_load(Path(path).read_text()))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise InputError(path, f"not a readable weights file ({exc})") from exc
    eval_caches = {}
    for spec in args.eval_sequence or []:
        name, _, path = spec.partition("=")
        eval_caches[name] = load_cache(path, levels=levels)
    seed_rows = []
    for seed, best in zip([params["seed"], *params["stability_seeds"]], bests, strict=True):
        w = Weights.from_mapping(best["weights"])
        row: dict = {"seed": seed, **w.to_json(), "objective": best["objective"],
                     "trials": best["trials_complete"]}
        for name, cache in eval_caches.items():
            sol = solve_sequence(cache.D, cache.M, levels, w, power, calibration, name)
            row[f"{name} mean level %"] = 100.0 * float(np.mean(levels[sol.indices]))
        seed_rows.append(row)
    loso = pd.DataFrame(leave_one_out(bests[0]["trials"], params["power_weight"]))
    curve = convergence(bests[0]["trials"])
    out = Path(args.out_stem)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".tuning-") as tmp:
        written = write_table(pd.DataFrame(seed_rows), Path(tmp) / f"{out.name}_seeds",
                              "Tuned weights of each tuning seed (λ_M = 1) and the mean light "
                              "level the oracle then chooses on each evaluation sequence")
        written += write_table(loso, Path(tmp) / f"{out.name}_loso",
                               "Leave one training sequence out: the trial best on the others, "
                               "its cost on the held-out one, and the best any trial reached")
        for path in written:
            os.replace(path, out.parent / path.name)
    _plot_convergence(curve, args.figure)
    return 0


def _plot_convergence(curve, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lightning_pipe.atomic import atomic_path

    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=120)
    if curve:
        n, value, best = zip(*curve, strict=True)
        ax.scatter(n, value, s=10, color="0.6", label="trial")
        ax.step(n, best, where="post", color="C1", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (lower is better)")
    ax.set_title("Oracle-weight tuning: convergence")
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    i = subparsers.add_parser("tune-init", parents=[common],
                              help="create a fresh Optuna study for the oracle weights")
    i.add_argument("--storage", required=True,
                   help="SQLite file holding the studies (config tuning.storage overrides it)")
    i.add_argument("--params", help="JSON tuning params")
    i.add_argument("--out", required=True, help="study file (storage + study name)")
    i.set_defaults(func=cmd_init)

    w = subparsers.add_parser("weights-file", parents=[common],
                              help="write hand-fixed oracle weights in the tuned file's format")
    w.add_argument("--weights", required=True, help="JSON {lambda_D, lambda_P, lambda_M, lambda_S}")
    w.add_argument("--out", required=True)
    w.set_defaults(func=cmd_weights_file)

    p = subparsers.add_parser("tune-worker", parents=[common],
                              help="run this worker's share of the Optuna trials")
    _study_arguments(p)
    p.add_argument("--worker", type=int, default=0)
    _trial_arguments(p, required=True)
    p.add_argument("--out", required=True, help="marker JSON written when the worker is done")
    p.set_defaults(func=cmd_worker)

    r = subparsers.add_parser("tune-report", parents=[common],
                              help="convergence plot, leave-one-out check, seed stability")
    r.add_argument("--best", nargs="+", required=True,
                   help="weights files of the primary seed, then each stability seed")
    r.add_argument("--eval-sequence", action="append",
                   help="name=results/scores/{seq}.npz of an evaluation sequence (repeat)")
    r.add_argument("--levels", required=True, help="JSON list of the candidate levels")
    r.add_argument("--power", help="JSON power model {slope, intercept}")
    r.add_argument("--calibration", required=True, help="results/oracle/calibration.json")
    r.add_argument("--params", help="JSON tuning params")
    r.add_argument("--out-stem", required=True, help="results/eval/tuning/tuning")
    r.add_argument("--figure", required=True, help="results/figures/tuning_convergence.png")
    r.set_defaults(func=cmd_report)

    b = subparsers.add_parser("tune-best", parents=[common],
                              help="write the best trial's weights (YAML), rechecked if asked")
    _study_arguments(b)
    _trial_arguments(b, required=False)
    b.add_argument("--out", required=True)
    b.set_defaults(func=cmd_best)


def _trial_arguments(p: argparse.ArgumentParser, required: bool) -> None:
    """What running trials takes (tune-worker; tune-best when it rechecks trials)."""
    p.add_argument("--sequence", action="append", required=required,
                   help="name=scores.npz,decomposition.parquet,gt.tum (training sequences only)")
    p.add_argument("--levels", required=required, help="JSON list of the candidate levels")
    p.add_argument("--power", help="JSON power model {slope, intercept}")
    p.add_argument("--vocab", help="ORB vocabulary for the orbslam3 backend")
    p.add_argument("--work-dir", required=required, help="scratch for the trials' runs")
    p.add_argument("--params", help="JSON tuning params")
    p.add_argument("--slam-params", help="JSON SLAM params")
    p.add_argument("--eval-params", help="JSON evaluation params")
    p.add_argument("--calibration", required=required, help="results/oracle/calibration.json")
    p.add_argument("--run-cache", help="directory of SLAM results keyed by schedule hash")


def _study_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--study-file", help="study file written by tune-init")
    p.add_argument("--storage", help="storage of the study (without --study-file): SQLite file, "
                   "journal:PATH or an RDB URL")
    p.add_argument("--study", default="oracle-weights", help="study name (without --study-file)")
