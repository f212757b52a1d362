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
        info = json.loads(Path(args.study_file).read_text())
        return info["storage"], info["study"]
    except (OSError, json.JSONDecodeError, KeyError) as exc:
        raise InputError(args.study_file, f"not a study file written by tune-init ({exc})") from exc


def _tuning_raw(args: argparse.Namespace) -> tuple[dict, str | None]:
    """The tuning params without ``storage`` (which the study code does not know) and it."""
    raw = dict(parse_json_object(args.params, "tuning") or {})
    return raw, raw.pop("storage", None)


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
    write_text_atomic(args.out, json.dumps({"storage": storage, "study": name,
                                            "params": params, "sampler": sampler},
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


def cmd_worker(args: argparse.Namespace) -> int:
    import numpy as np

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.evaluation.aggregate import eval_params
    from lightning_pipe.slam.settings import slam_params
    from lightning_pipe.tuning.study import (
        TrialContext,
        parse_sequence_arg,
        run_worker,
        tuning_params,
        worker_share,
    )

    params = tuning_params(_tuning_raw(args)[0])
    levels = np.asarray(json.loads(args.levels), np.float64)
    sequences = [parse_sequence_arg(s) for s in args.sequence]
    ctx = TrialContext(sequences, levels, parse_json_object(args.power, "power"),
                       slam_params(parse_json_object(args.slam_params, "slam")),
                       eval_params(parse_json_object(args.eval_params, "evaluation")),
                       Path(args.vocab) if args.vocab else None,
                       Path(args.work_dir), params)
    n = worker_share(params["trials"], params["workers"], args.worker)
    storage, study = _study_of(args)
    ran = run_worker(storage, study, ctx, args.worker, n) if n else 0
    write_text_atomic(args.out, json.dumps({"worker": args.worker, "trials": ran,
                                            "study": study}) + "\n")
    return 0


def cmd_best(args: argparse.Namespace) -> int:
    import yaml

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.tuning.study import best_weights

    best = best_weights(*_study_of(args))
    write_text_atomic(args.out, yaml.safe_dump(best, sort_keys=False))
    return 0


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
    p.add_argument("--sequence", action="append", required=True,
                   help="name=scores.npz,decomposition.parquet,gt.tum (training sequences only)")
    p.add_argument("--levels", required=True, help="JSON list of the candidate levels")
    p.add_argument("--power", help="JSON power model {slope, intercept}")
    p.add_argument("--vocab", help="ORB vocabulary for the orbslam3 backend")
    p.add_argument("--work-dir", required=True, help="scratch for the trials' runs")
    p.add_argument("--params", help="JSON tuning params")
    p.add_argument("--slam-params", help="JSON SLAM params")
    p.add_argument("--eval-params", help="JSON evaluation params")
    p.add_argument("--out", required=True, help="marker JSON written when the worker is done")
    p.set_defaults(func=cmd_worker)

    b = subparsers.add_parser("tune-best", parents=[common],
                              help="write the best trial's weights (YAML)")
    _study_arguments(b)
    b.add_argument("--out", required=True)
    b.set_defaults(func=cmd_best)


def _study_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--study-file", help="study file written by tune-init")
    p.add_argument("--storage", help="storage of the study (without --study-file): SQLite file, "
                   "journal:PATH or an RDB URL")
    p.add_argument("--study", default="oracle-weights", help="study name (without --study-file)")
