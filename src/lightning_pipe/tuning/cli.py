"""``tune-worker`` (run trials in a shared study) and ``tune-best`` (write the tuned weights)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lightning_pipe.errors import ConfigError


def _json(text: str | None, key: str) -> dict:
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(key, f"not valid JSON ({exc})") from exc
    if not isinstance(value, dict):
        raise ConfigError(key, "must be a JSON object")
    return value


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

    params = tuning_params(_json(args.params, "tuning"))
    levels = np.asarray(json.loads(args.levels), np.float64)
    sequences = [parse_sequence_arg(s) for s in args.sequence]
    ctx = TrialContext(sequences, levels, _json(args.power, "power"),
                       slam_params(_json(args.slam_params, "slam")),
                       eval_params(_json(args.eval_params, "evaluation")),
                       Path(args.vocab) if args.vocab else None,
                       Path(args.work_dir), params)
    n = worker_share(params["trials"], params["workers"], args.worker)
    ran = run_worker(args.storage, args.study, ctx, args.worker, n) if n else 0
    write_text_atomic(args.out, json.dumps({"worker": args.worker, "trials": ran,
                                            "study": args.study}) + "\n")
    return 0


def cmd_best(args: argparse.Namespace) -> int:
    import yaml

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.tuning.study import best_weights

    best = best_weights(args.storage, args.study)
    write_text_atomic(args.out, yaml.safe_dump(best, sort_keys=False))
    return 0


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("tune-worker", parents=[common],
                              help="run this worker's share of the Optuna trials")
    p.add_argument("--storage", required=True, help="SQLite file of the shared study")
    p.add_argument("--study", default="oracle-weights")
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
    b.add_argument("--storage", required=True)
    b.add_argument("--study", default="oracle-weights")
    b.add_argument("--out", required=True)
    b.set_defaults(func=cmd_best)
