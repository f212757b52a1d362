"""Commands ``oracle``, ``schedule-constant``, ``schedule-feedback`` and ``schedule-figure``.

All four take the oracle block of the config as ``--params`` and read only their keys:
``levels``, ``weights`` {lambda_D, lambda_P, lambda_M, lambda_S}, ``power`` {slope,
intercept}, ``feedback`` {target, kp, ki, period_frames, initial_level, deadband},
``figure`` {insets}, ``seed``.
"""

from __future__ import annotations

import argparse
import logging

log = logging.getLogger(__name__)

ORACLE_KEYS = {"levels", "weights", "power", "feedback", "figure", "seed"}
PARAMS_HELP = ("the oracle block as JSON: levels, weights {lambda_D, lambda_P, lambda_M, "
               "lambda_S}, power {slope, intercept}, feedback {...}, figure {insets}, seed")


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("oracle", parents=[common],
                              help="optimal intensity schedule of a sequence (exact min-sum DP)")
    p.add_argument("--scores", required=True, help="results/scores/{seq}.npz")
    p.add_argument("--decomposition", required=True,
                   help="results/relit/{seq}.parquet (frames, timestamps; checked against the cache)")
    p.add_argument("--out", required=True, help="results/schedules/{seq}/oracle.parquet")
    p.add_argument("--weights", help="JSON/YAML file with lambda_D, lambda_P, lambda_M, lambda_S "
                                     "(e.g. the tuned weights); overrides params.weights")
    p.add_argument("--params", default="{}", help=PARAMS_HELP)
    p.set_defaults(func=run_oracle)

    c = subparsers.add_parser("schedule-constant", parents=[common],
                              help="a constant-level schedule (const000 ... const100)")
    c.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    which = c.add_mutually_exclusive_group(required=True)
    which.add_argument("--level", type=float, help="light level in [0, 1], one of params.levels")
    which.add_argument("--name", help="schedule name const000 ... const100")
    c.add_argument("--out", required=True, help="results/schedules/{seq}/const{LLL}.parquet")
    c.add_argument("--params", default="{}", help=PARAMS_HELP)
    c.set_defaults(func=run_constant)

    f = subparsers.add_parser("schedule-feedback", parents=[common],
                              help="brightness-feedback (PI, auto-exposure-like) schedule")
    f.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    f.add_argument("--out", required=True, help="results/schedules/{seq}/feedback.parquet")
    f.add_argument("--params", default="{}", help=PARAMS_HELP)
    f.set_defaults(func=run_feedback_command)

    g = subparsers.add_parser("schedule-figure", parents=[common],
                              help="schedule over time with representative frames (Fig. 1a)")
    g.add_argument("--schedule", required=True, help="results/schedules/{seq}/oracle.parquet")
    g.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    g.add_argument("--out", required=True, help="results/figures/oracle_{seq}.png")
    g.add_argument("--compare", help="a second schedule to draw (e.g. ilc.parquet)")
    g.add_argument("--title", default="", help="figure title (e.g. the sequence name)")
    g.add_argument("--params", default="{}", help=PARAMS_HELP)
    g.set_defaults(func=run_figure)


def _params(text: str):
    from lightning_pipe.params import Params, parse_json_object

    params = Params(parse_json_object(text), "oracle")
    params.check_known(ORACLE_KEYS)
    return params


def _check_frames(schedule_path, schedule, table) -> None:
    import numpy as np

    from lightning_pipe.errors import InputError

    frames = table.table.column("frame_index")
    if len(schedule) != len(frames) or not np.array_equal(schedule.frame_index, frames):
        raise InputError(schedule_path, f"covers {len(schedule)} frames that are not the "
                                        f"{len(frames)} frames of {table.path}")


def run_oracle(args: argparse.Namespace) -> int:
    import numpy as np

    from lightning_pipe.errors import ConfigError
    from lightning_pipe.oracle.dp import optimal_schedule, schedule_energy
    from lightning_pipe.oracle.energy import PowerModel, Weights, energy_terms, read_weights_file
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import Schedule, write_schedule
    from lightning_pipe.scores.cache import file_sha256, load_cache

    params = _params(args.params)
    levels = params.levels()
    if args.weights:
        weights = read_weights_file(args.weights)
    elif "weights" in params.data:
        weights = Weights.from_mapping(params.data["weights"], "oracle.weights")
    else:
        raise ConfigError("oracle.weights", "missing: give --weights FILE or params "
                                            "weights {lambda_D, lambda_P, lambda_M, lambda_S}")
    power = PowerModel.from_mapping(params.data.get("power"), "oracle.power")
    table = DecompositionTable(args.decomposition)
    cache = load_cache(args.scores, n_frames=len(table), levels=levels,
                       input_sha256=file_sha256(table.path))
    unary, pairwise = energy_terms(cache.D, cache.M, levels, weights, power)
    indices, energy = optimal_schedule(unary, pairwise)
    check = schedule_energy(indices, unary, pairwise)
    if not np.isclose(check, energy, rtol=1e-9, atol=1e-9):
        raise RuntimeError(f"DP energy {energy} != recomputed {check}")
    t = np.arange(len(indices))
    lv = levels.astype(np.float64)
    match_next = np.full(len(t), np.nan)
    smooth_next = np.full(len(t), np.nan)
    if len(t) > 1:
        match_next[:-1] = cache.M[t[:-1], indices[:-1], indices[1:]]
        smooth_next[:-1] = np.abs(lv[indices[1:]] - lv[indices[:-1]])
    terms = {"D": cache.D[t, indices].astype(np.float64),
             "P": power.normalised(lv[indices]),
             "unary": unary[t, indices],
             "match_next": match_next,
             "smooth_next": smooth_next}
    constant_energies = {f"{float(lv[k]):.2f}": schedule_energy(np.full(len(t), k), unary, pairwise)
                         for k in range(len(lv))}
    schedule = Schedule("oracle", table.table.column("frame_index"), table.timestamps_ns, indices,
                        levels, terms,
                        parameters={"weights": weights.to_json(), "power": power.to_json(),
                                    "power_normalisation": "P(k) / P(1)", "energy": energy,
                                    "constant_energies": constant_energies,
                                    "scorer": cache.meta.get("scorer"),
                                    "matcher": cache.meta.get("matcher"),
                                    "scores": {"path": str(args.scores),
                                               "sha256": file_sha256(args.scores)}})
    write_schedule(args.out, schedule)
    log.info("oracle %s: energy %.4f over %d frames, mean level %.2f (best constant %.4f)",
             args.out, energy, len(t), float(lv[indices].mean()), min(constant_energies.values()))
    return 0


def run_constant(args: argparse.Namespace) -> int:
    from lightning_pipe.levels import constant_level
    from lightning_pipe.oracle.baselines import constant_schedule
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import write_schedule

    params = _params(args.params)
    levels = params.levels()
    level = constant_level(args.name) if args.name is not None else float(args.level)
    table = DecompositionTable(args.decomposition)
    schedule = constant_schedule(level, levels, table.table.column("frame_index"),
                                 table.timestamps_ns)
    write_schedule(args.out, schedule)
    log.info("wrote %s (%s)", args.out, schedule.name)
    return 0


def run_feedback_command(args: argparse.Namespace) -> int:
    from lightning_pipe.oracle.baselines import FeedbackParams, feedback_schedule
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import write_schedule

    params = _params(args.params)
    levels = params.levels()
    settings = FeedbackParams.from_mapping(params.data.get("feedback"), "oracle.feedback")
    seed = params.integer("seed", 0, minimum=0)
    table = DecompositionTable(args.decomposition)
    schedule = feedback_schedule(table, levels, settings, seed)
    write_schedule(args.out, schedule)
    log.info("feedback %s: mean level %.2f", args.out, float(schedule.level.mean()))
    return 0


def run_figure(args: argparse.Namespace) -> int:
    from lightning_pipe.oracle.figure import plot_schedule
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import read_schedule

    params = _params(args.params)
    levels = params.levels()
    insets = params.block("figure")
    insets.check_known({"insets"})
    count = insets.integer("insets", 5, minimum=1, maximum=12)
    table = DecompositionTable(args.decomposition)
    schedule = read_schedule(args.schedule, levels)
    _check_frames(args.schedule, schedule, table)
    compare = None
    if args.compare:
        compare = read_schedule(args.compare, levels)
        _check_frames(args.compare, compare, table)
    plot_schedule(args.out, schedule, table, title=args.title, insets=count, compare=compare)
    log.info("wrote %s", args.out)
    return 0
