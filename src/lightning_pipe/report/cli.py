"""``tables``: assemble every table of the paper into one directory (``results/tables``);
``budget``: the time budget by stage from Snakemake's benchmark files; ``learning-curve``:
what CLID's training time bought, from its two training logs."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path


def cmd_tables(args: argparse.Namespace) -> int:
    from lightning_pipe.atomic import atomic_path
    from lightning_pipe.errors import InputError
    from lightning_pipe.report.slam_tables import (
        write_imitation_table,
        write_online_table,
        write_slam_tables,
    )

    roles = json.loads(args.roles) if args.roles else {}
    with atomic_path(args.out_dir) as tmp:
        tmp.mkdir(parents=True)
        if args.sequences:
            write_slam_tables(args.eval_dir, tmp, args.sequences, roles, args.conditions,
                              args.with_ilc)
        if args.online_runs:
            write_online_table(args.online_eval_dir, tmp, args.online_runs)
        evals = [p for p in args.policy_evals or [] if p]
        if evals:
            write_imitation_table(evals, roles, tmp)
        for extra in args.include or []:
            src = Path(extra)
            if not src.is_file():
                raise InputError(src, "table to include does not exist")
            shutil.copy2(src, tmp / src.name)
    return 0


def cmd_budget(args: argparse.Namespace) -> int:
    import logging

    from lightning_pipe.report.budget import write_budget

    paths = write_budget(args.benchmarks, args.out, depth=args.depth)
    logging.getLogger("lightning_pipe").info("time budget: %s", ", ".join(map(str, paths)))
    return 0


def cmd_learning_curve(args: argparse.Namespace) -> int:
    from lightning_pipe.report.learning_curve import write_learning_curve

    write_learning_curve(args.pretrain_log, args.finetune_log, args.out, args.figure)
    return 0


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("tables", parents=[common],
                              help="assemble the paper's tables (csv, md, tex) in one directory")
    p.add_argument("--eval-dir", default="results/eval", help="offline condition files")
    p.add_argument("--sequences", nargs="*", default=[], help="offline sequences (rows)")
    p.add_argument("--roles", help="JSON {sequence: train|eval}")
    p.add_argument("--conditions", nargs="*", default=[], help="conditions of the sweep table")
    p.add_argument("--with-ilc", action="store_true", help="add the offline ILC column")
    p.add_argument("--online-eval-dir", default="results/eval/online")
    p.add_argument("--online-runs", nargs="*", default=[], help="online runs (Table III rows)")
    p.add_argument("--include", nargs="*", help="finished tables to copy in (e.g. relighting)")
    p.add_argument("--policy-evals", nargs="*", default=[],
                   help="results/policy/eval/{seq}.json (ILC against the oracle, per sequence)")
    p.add_argument("--out-dir", required=True)
    p.set_defaults(func=cmd_tables)

    b = subparsers.add_parser("budget", parents=[common],
                              help="sum Snakemake benchmark files into a time budget by stage")
    b.add_argument("--benchmarks", default="benchmarks",
                   help="folder of benchmark TSVs (benchmarks/<stage>/...)")
    b.add_argument("--out", required=True,
                   help="output stem: writes STEM.csv, STEM.md and STEM.tex")
    b.add_argument("--depth", type=int, default=1, choices=range(1, 6), metavar="N",
                   help="group by the first N folders below --benchmarks (default 1: stage)")
    b.set_defaults(func=cmd_budget)

    c = subparsers.add_parser("learning-curve", parents=[common],
                              help="CLID's held-out PSNR/SSIM against training steps and time")
    c.add_argument("--pretrain-log", required=True, help="results/clid/pretrain_log.csv")
    c.add_argument("--finetune-log", required=True, help="results/clid/finetune_log.csv")
    c.add_argument("--out", required=True,
                   help="output stem: writes STEM.csv, STEM.md and STEM.tex")
    c.add_argument("--figure", required=True, help="PNG: training loss and held-out PSNR")
    c.set_defaults(func=cmd_learning_curve)
