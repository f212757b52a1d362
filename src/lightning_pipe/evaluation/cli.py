"""Subcommands ``evaluate`` (score any trajectory pair) and ``evaluate-condition``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lightning_pipe.params import parse_json_object


def cmd_evaluate(args: argparse.Namespace) -> int:
    from lightning_pipe.evaluation.aggregate import eval_params, score_files

    params = eval_params(parse_json_object(args.params, "evaluation"))
    if args.min_run is not None:
        params = eval_params({**params, "min_run": args.min_run})
    result = score_files(args.gt, args.est, args.mode, args.states, params)
    print(json.dumps(result, allow_nan=False))
    return 0


def cmd_condition(args: argparse.Namespace) -> int:
    from lightning_pipe.evaluation.aggregate import eval_params, evaluate_condition, write_condition

    params = eval_params(parse_json_object(args.params, "evaluation"))
    result = evaluate_condition(args.gt, args.runs, args.schedule, params)
    write_condition(args.out, result)
    return 0


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser(
        "evaluate", parents=[common],
        help="score an estimated TUM trajectory against ground truth (C, ATE, WRMSE as JSON)")
    p.add_argument("--gt", required=True, type=Path, help="ground-truth TUM file")
    p.add_argument("--est", required=True, type=Path, help="estimated TUM file")
    p.add_argument("--mode", choices=("mono", "stereo"), default="mono",
                   help="mono: Sim(3) alignment (default); stereo: SE(3)")
    p.add_argument("--states", type=Path,
                   help="the run's states.csv: count only sustained tracking, align per map")
    p.add_argument("--min-run", type=int, help="override evaluation.min_run")
    p.add_argument("--params", help="evaluation block as a JSON object")
    p.set_defaults(func=cmd_evaluate)

    p = subparsers.add_parser(
        "evaluate-condition", parents=[common],
        help="metrics of a condition's repeated runs, with median and spread -> JSON")
    p.add_argument("--gt", required=True, type=Path, help="ground truth (results/frames/{seq}/{rec}.tum)")
    p.add_argument("--runs", required=True, nargs="+", type=Path, help="run directories")
    p.add_argument("--schedule", required=True, type=Path,
                   help="the schedule (or frame table) the runs used: light level and power")
    p.add_argument("--out", required=True, type=Path, help="results/eval/{seq}/{sched}.json")
    p.add_argument("--params", help="evaluation block as a JSON object")
    p.set_defaults(func=cmd_condition)
