"""Commands ``schedule-constant`` and ``schedule-feedback``: the fixed baselines' schedules.

They live apart from :mod:`.cli` so that their code version (the import closure that the
workflow hashes into each rule's params) holds the baselines' code and not the oracle's
solver, calibration or tracking risk. A change to the oracle then reruns the oracle's
schedules and their SLAM runs, not the eleven constant schedules of every sequence and their
runs, whose bytes it cannot change. :mod:`.cli` registers these commands; this module never
imports it.
"""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

from lightning_pipe.oracle.stage_params import PARAMS_HELP, parse_params

if TYPE_CHECKING:
    from lightning_pipe.relight import DecompositionTable

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    c = subparsers.add_parser("schedule-constant", parents=[common],
                              help="a constant-level schedule (const000 ... const100)")
    c.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    which = c.add_mutually_exclusive_group(required=True)
    which.add_argument("--level", type=float, help="light level in [0, 1], one of params.levels")
    which.add_argument("--name", help="schedule name const000 ... const100")
    c.add_argument("--out", required=True, help="results/schedules/{seq}/const{LLL}.parquet")
    c.add_argument("--params", default="{}", help=PARAMS_HELP + "; reads levels")
    c.set_defaults(func=run_constant)

    f = subparsers.add_parser("schedule-feedback", parents=[common],
                              help="brightness-feedback (PI, auto-exposure-like) schedule")
    f.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    f.add_argument("--out", required=True, help="results/schedules/{seq}/feedback.parquet")
    f.add_argument("--params", default="{}",
                   help=PARAMS_HELP + "; reads levels, feedback, seed")
    f.set_defaults(func=run_feedback)


def _frames_of(path: str) -> DecompositionTable:
    """The decomposition a schedule is made for; a schedule of no frames is refused."""
    from lightning_pipe.errors import InputError
    from lightning_pipe.relight import DecompositionTable

    table = DecompositionTable(path)
    if len(table) == 0:
        raise InputError(path, "has no frames")
    return table


def run_constant(args: argparse.Namespace) -> int:
    from lightning_pipe.levels import constant_level
    from lightning_pipe.oracle.baselines import constant_schedule
    from lightning_pipe.schedules import write_schedule

    levels = parse_params(args.params).levels()
    level = constant_level(args.name) if args.name is not None else float(args.level)
    table = _frames_of(args.decomposition)
    schedule = constant_schedule(level, levels, table.table.column("frame_index"),
                                 table.timestamps_ns)
    write_schedule(args.out, schedule)
    log.info("wrote %s (%s)", args.out, schedule.name)
    return 0


def run_feedback(args: argparse.Namespace) -> int:
    from lightning_pipe.oracle.baselines import FeedbackParams, feedback_schedule
    from lightning_pipe.schedules import write_schedule

    params = parse_params(args.params)
    levels = params.levels()
    settings = FeedbackParams.from_mapping(params.data.get("feedback"), "oracle.feedback")
    seed = params.integer("seed", minimum=0)
    table = _frames_of(args.decomposition)
    schedule = feedback_schedule(table, levels, settings, seed)
    write_schedule(args.out, schedule)
    log.info("feedback %s: mean level %.2f", args.out, float(schedule.level.mean()))
    return 0
