"""Commands ``oracle``, ``oracle-calibrate``, ``energy-terms`` and ``schedule-figure``; the
baseline schedules' commands (``schedule-constant``, ``schedule-feedback``) are registered
from :mod:`.baselines_cli`, which does not import this module (see there for why).

All of them take the oracle block of the config as ``--params`` and read only their keys
(:mod:`.stage_params`).
"""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING, Any

from lightning_pipe.oracle import baselines_cli
from lightning_pipe.oracle.stage_params import PARAMS_HELP, parse_params

if TYPE_CHECKING:
    from collections.abc import Iterable

    from lightning_pipe.oracle.risk import TrackingCurve
    from lightning_pipe.oracle.solve import EnergyCalibration
    from lightning_pipe.params import Params

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("oracle", parents=[common],
                              help="optimal intensity schedule of a sequence (exact min-sum DP)")
    p.add_argument("--scores", required=True, help="results/scores/{seq}.npz")
    p.add_argument("--decomposition", required=True,
                   help="results/relit/{seq}.parquet (frames, timestamps; checked against the cache)")
    p.add_argument("--out", required=True, help="results/schedules/{seq}/oracle.parquet")
    p.add_argument("--weights", help="JSON/YAML file with lambda_D, lambda_P, lambda_M, lambda_S "
                                     "(e.g. the tuned weights); overrides params.weights")
    p.add_argument("--calibration", required=True,
                   help="results/oracle/calibration.json (term ranges from the training caches)")
    p.add_argument("--sequence", help="the sequence's name (for error messages)")
    p.add_argument("--params", default="{}", help=PARAMS_HELP)
    p.set_defaults(func=run_oracle)

    cal = subparsers.add_parser("oracle-calibrate", parents=[common],
                                help="fit the energy terms' ranges on the training caches")
    cal.add_argument("--sequence", action="append", default=[], required=True,
                     help="name=results/scores/{seq}.npz (training sequences only; repeat)")
    cal.add_argument("--sweep-run", nargs=3, action="append", default=[],
                     metavar=("SEQUENCE", "LEVEL", "RUN_DIR"),
                     help="a training sequence's constant-level relit SLAM run "
                          "(results/slam/{seq}/const{NNN}/run{r}; repeat): the tracking "
                          "risk's curve (needed when calibration.tracking_risk.weight > 0)")
    cal.add_argument("--trust-run", nargs=4, action="append", default=[],
                     metavar=("SEQUENCE", "LEVEL", "SOURCE", "RUN_DIR"),
                     help="a training sequence's SLAM run at a reference level, SOURCE relit "
                          "(results/slam/{seq}/const{NNN}/run{r}) or recorded "
                          "(results/slam/{seq}/real{NNN}/run{r}); repeat: the relit-trust "
                          "check (needed when calibration.relit_trust.enabled)")
    cal.add_argument("--capture-level", type=float, default=0.5,
                     help="the level the relit frames were captured at (recording.capture_level)")
    cal.add_argument("--min-run", type=int, default=None,
                     help="OK frames in a row that count as tracking, for the tracking risk and "
                          "the relit-trust check (evaluation.min_run, its default when absent: "
                          "the same frames the evaluation counts)")
    cal.add_argument("--out", required=True, help="results/oracle/calibration.json")
    cal.add_argument("--params", default="{}", help=PARAMS_HELP)
    cal.set_defaults(func=run_calibrate)

    et = subparsers.add_parser("energy-terms", parents=[common],
                               help="diagnostics table: each energy term's range per sequence")
    et.add_argument("--sequence", action="append", default=[], required=True,
                    help="name=scores.npz,oracle.parquet (repeat)")
    et.add_argument("--roles", nargs="*", help="name=train|eval")
    et.add_argument("--calibration", required=True, help="results/oracle/calibration.json")
    et.add_argument("--out-stem", required=True,
                    help="results/eval/energy/energy_terms (writes .csv, .md, .tex)")
    et.add_argument("--params", default="{}", help=PARAMS_HELP)
    et.set_defaults(func=run_energy_terms)

    baselines_cli.register(subparsers, common)

    g = subparsers.add_parser("schedule-figure", parents=[common],
                              help="schedule over time with representative frames (Fig. 1a)")
    g.add_argument("--schedule", required=True, help="results/schedules/{seq}/oracle.parquet")
    g.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    g.add_argument("--out", required=True, help="results/figures/oracle_{seq}.png")
    g.add_argument("--compare", help="a second schedule to draw (e.g. ilc.parquet)")
    g.add_argument("--title", default="", help="figure title (e.g. the sequence name)")
    g.add_argument("--params", default="{}", help=PARAMS_HELP)
    g.set_defaults(func=run_figure)


def _check_frames(schedule_path, schedule, table) -> None:
    import numpy as np

    from lightning_pipe.errors import InputError

    frames = table.table.column("frame_index")
    if len(schedule) != len(frames) or not np.array_equal(schedule.frame_index, frames):
        raise InputError(schedule_path, f"covers {len(schedule)} frames that are not the "
                                        f"{len(frames)} frames of {table.path}")


def run_oracle(args: argparse.Namespace) -> int:
    import numpy as np

    from lightning_pipe.digest import file_sha256
    from lightning_pipe.oracle.dp import schedule_energy
    from lightning_pipe.oracle.energy import PowerModel
    from lightning_pipe.oracle.solve import read_calibration, solve_sequence, term_swings
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import Schedule, write_schedule
    from lightning_pipe.scores.cache import load_cache

    params = parse_params(args.params)
    levels = params.levels()
    weights = _weights(args, params)
    power = PowerModel.from_mapping(params.data.get("power"), "oracle.power")
    calibration = read_calibration(args.calibration)
    table = DecompositionTable(args.decomposition)
    cache = load_cache(args.scores, n_frames=len(table), levels=levels,
                       input_sha256=file_sha256(table.path))
    name = args.sequence or table.path.stem
    solution = solve_sequence(cache.D, cache.M, levels, weights, power, calibration, name)
    indices, energy = solution.indices, solution.energy
    lv = levels.astype(np.float64)
    t = np.arange(len(indices))
    constant_energies = {f"{float(lv[k]):.2f}": schedule_energy(np.full(len(t), k),
                                                                solution.unary, solution.pairwise)
                         for k in range(len(lv))}
    schedule = Schedule("oracle", table.table.column("frame_index"), table.timestamps_ns, indices,
                        levels, solution.terms(lv, power),
                        parameters={"weights": weights.to_json(), "power": power.to_json(),
                                    "power_normalisation": "P(k) / P(1)", "energy": energy,
                                    "constant_energies": constant_energies,
                                    "calibration": calibration.to_json(),
                                    "term_swings": term_swings(solution.d_unit, solution.m_unit,
                                                               lv, power),
                                    "scorer": cache.meta.get("scorer"),
                                    "matcher": cache.meta.get("matcher"),
                                    "scores": {"path": str(args.scores),
                                               "sha256": file_sha256(args.scores)}})
    write_schedule(args.out, schedule)
    log.info("oracle %s: energy %.4f over %d frames, mean level %.2f (best constant %.4f)",
             args.out, energy, len(t), float(lv[indices].mean()), min(constant_energies.values()))
    return 0


def _weights(args: argparse.Namespace, params):
    from lightning_pipe.errors import ConfigError
    from lightning_pipe.oracle.energy import Weights, read_weights_file

    if args.weights:
        return read_weights_file(args.weights)
    if "weights" in params.data:
        return Weights.from_mapping(params.data["weights"], "oracle.weights")
    raise ConfigError("oracle.weights", "missing: give --weights FILE or params "
                                        "weights {lambda_D, lambda_P, lambda_M, lambda_S}")


def _named_files(specs: list[str], fields: int, option: str) -> dict[str, list[str]]:
    """``name=path[,path...]`` arguments -> {name: [paths]} (each path checked to exist)."""
    from pathlib import Path

    from lightning_pipe.errors import ConfigError, InputError

    out: dict[str, list[str]] = {}
    for spec in specs:
        name, _, rest = spec.partition("=")
        paths = rest.split(",") if rest else []
        if not name or len(paths) != fields:
            raise ConfigError(option, f"expected name={','.join(['path'] * fields)}, got {spec!r}")
        for path in paths:
            if not Path(path).is_file():
                raise InputError(path, "does not exist")
        if name in out:
            raise ConfigError(option, f"sequence {name!r} given twice")
        out[name] = paths
    return out


def _sweep_runs(specs: list[list[str]], sequences: set[str]
                ) -> dict[str, dict[float, list[str]]]:
    """``--sweep-run SEQ LEVEL DIR`` arguments -> {sequence: {level: [run dirs]}} (checked)."""
    out: dict[str, dict[float, list[str]]] = {}
    for seq, level_text, run in specs:
        level = _run_level("--sweep-run", seq, level_text, run, sequences, "sweep run")
        out.setdefault(seq, {}).setdefault(level, []).append(run)
    return out


def _run_level(option: str, seq: str, level_text: str, run: str, sequences: Iterable[str],
               what: str) -> float:
    """The level of one ``option SEQ LEVEL … RUN`` argument, checked: a known sequence, a
    level in [0, 1], a run with a states file."""
    import math
    from pathlib import Path

    from lightning_pipe.errors import ConfigError, InputError

    if seq not in sequences:
        raise ConfigError(option, f"sequence {seq!r} is not one of the --sequence "
                                  f"caches {sorted(sequences)}")
    try:
        level = float(level_text)
    except ValueError:
        level = math.nan
    if not (math.isfinite(level) and 0.0 <= level <= 1.0):
        raise ConfigError(option, f"level must be a number in [0, 1], got {level_text!r} "
                                  f"(run {run})")
    if not (Path(run) / "states.csv").is_file():
        raise InputError(Path(run) / "states.csv", f"{what} has no states file")
    return level


def _tracking_curve(risk: Params, sweep: dict[str, dict[float, list[str]]], caches: dict,
                    min_run: int) -> TrackingCurve:
    """The training sweep's tracked share against M (``oracle.risk``), from the runs' states."""
    from pathlib import Path

    import numpy as np

    from lightning_pipe.errors import ConfigError
    from lightning_pipe.evaluation.aggregate import read_states
    from lightning_pipe.oracle.risk import fit_tracking_curve, sweep_samples

    edges = risk.data["bins"]
    if not (isinstance(edges, list) and len(edges) >= 2
            and all(isinstance(e, int | float) and not isinstance(e, bool) for e in edges)
            and all(a < b for a, b in zip(edges[:-1], edges[1:], strict=False))):
        raise ConfigError(risk.key("bins"), f"must be at least two increasing numbers, got "
                                            f"{edges!r}")
    missing = sorted(set(caches) - set(sweep))
    if missing:
        raise ConfigError(risk.key("weight"), f"is > 0 but training sequences {missing} have "
                                              "no --sweep-run: the tracking risk needs their "
                                              "constant-level SLAM runs")
    m_values, tracked = [], []
    for seq, by_level in sweep.items():
        runs = {level: [read_states(Path(r) / "states.csv")[1] for r in dirs]
                for level, dirs in by_level.items()}
        m, t = sweep_samples(caches[seq].M, caches[seq].levels, runs, seq, min_run=min_run)
        m_values.append(m)
        tracked.append(t)
    return fit_tracking_curve(np.concatenate(m_values), np.concatenate(tracked),
                              [float(e) for e in edges], ", ".join(sorted(sweep)))


def _relit_trust(trust: Params, specs: list[list[str]], capture_level: float, caches: dict,
                 calibration: EnergyCalibration, min_run: int) -> EnergyCalibration:
    """The calibration with its untrusted levels (``oracle.trust``), from the reference runs."""
    import dataclasses
    from pathlib import Path

    import numpy as np

    from lightning_pipe.errors import ConfigError, InputError
    from lightning_pipe.evaluation.aggregate import read_states
    from lightning_pipe.oracle.risk import tracked_per_frame
    from lightning_pipe.oracle.trust import checks_from_runs, untrusted_levels

    tolerance = trust.number("tolerance", minimum=0.0, maximum=1.0)
    relit_min = trust.number("relit_tracked", minimum=0.0, maximum=1.0)
    recorded_max = trust.number("recorded_tracked", minimum=0.0, maximum=1.0)
    runs: dict[tuple[str, float], dict[str, list[str]]] = {}
    for seq, level_text, source, run in specs:
        if source not in ("relit", "recorded"):
            raise ConfigError("--trust-run", f"source must be relit or recorded, got "
                                             f"{source!r} (run {run})")
        level = _run_level("--trust-run", seq, level_text, run, caches,
                           "reference-level run")
        runs.setdefault((seq, level), {"relit": [], "recorded": []})[source].append(run)
    missing = sorted(set(caches) - {seq for seq, _ in runs})
    if missing:
        raise ConfigError(trust.key("enabled"), f"is true but training sequences {missing} "
                                                "have no --trust-run: the check needs their "
                                                "reference recordings' runs")
    tracked: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}
    for (seq, level), by_source in runs.items():
        for source, dirs in by_source.items():
            if not dirs:
                raise ConfigError("--trust-run", f"{seq} at level {level:g} has no {source} "
                                                 "runs to compare with")
        frames = int(caches[seq].D.shape[0])
        relit, recorded = (
            tracked_per_frame([read_states(Path(r) / "states.csv")[1] for r in by_source[s]],
                              frames, min_run) for s in ("relit", "recorded"))
        tracked[(seq, level)] = (relit, recorded)
    checks = checks_from_runs(tracked, relit_min, recorded_max)
    levels = [float(k) for k in next(iter(caches.values())).levels]
    untrusted = untrusted_levels(levels, capture_level, checks, tolerance)
    for c in checks:
        log.info("relit trust: %s at %g %%: relit tracks where the recording does not on "
                 "%.3f of %d frames", c.sequence, 100 * c.level, c.optimistic_share, c.frames)
    log.info("relit trust (tolerance %g): levels left out %s", tolerance,
             [f"{100 * k:g} %" for k in untrusted])
    if len(untrusted) >= len(levels):
        raise InputError(", ".join(sorted(caches)), "every level is untrusted by the relit "
                                                    "check: nothing left to schedule")
    return dataclasses.replace(calibration, untrusted=untrusted, trust_checks=tuple(checks),
                               trust_tolerance=tolerance)


def _min_run(value: int | None) -> int:
    """``--min-run``, or ``evaluation.min_run``'s default when absent; at least 1."""
    from lightning_pipe.errors import ConfigError
    from lightning_pipe.params import defaults

    min_run = int(defaults("evaluation")["min_run"]) if value is None else value
    if min_run < 1:
        raise ConfigError("--min-run", f"must be at least 1, got {min_run}")
    return min_run


def run_calibrate(args: argparse.Namespace) -> int:
    import dataclasses
    import json

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.oracle.solve import fit_calibration
    from lightning_pipe.scores.cache import load_cache

    params = parse_params(args.params)
    min_run = _min_run(args.min_run)
    block = params.block("calibration")
    block.check_known({"percentiles", "tracking_risk", "relit_trust"})
    pct = block.data["percentiles"]
    files = _named_files(args.sequence, 1, "--sequence")
    # every cache scored at the same levels: one scale for the terms of every sequence
    caches: dict[str, Any] = {}
    for name, paths in files.items():
        first = next(iter(caches.values()), None)
        caches[name] = load_cache(paths[0], levels=None if first is None else first.levels)
    calibration = fit_calibration(caches, pct)
    risk = block.block("tracking_risk")
    risk.check_known({"weight", "bins"})
    weight = risk.number("weight", minimum=0.0)
    sweep = _sweep_runs(args.sweep_run, set(caches))
    if weight > 0:
        curve = _tracking_curve(risk, sweep, caches, min_run)
        calibration = dataclasses.replace(calibration, tracking=curve, risk_weight=weight)
        log.info("tracking risk (weight %g) from %d sweep runs: M %s, tracked %s", weight,
                 sum(len(d) for by in sweep.values() for d in by.values()),
                 [round(m, 3) for m in curve.matching], [round(p, 3) for p in curve.tracked])
    trust = block.block("relit_trust")
    trust.check_known({"enabled", "tolerance", "relit_tracked", "recorded_tracked"})
    if trust.boolean("enabled"):
        calibration = _relit_trust(trust, args.trust_run, args.capture_level, caches,
                                   calibration, min_run)
    write_text_atomic(args.out, json.dumps(calibration.to_json(), indent=2) + "\n")
    log.info("calibration from %s: utility [%.4f, %.4f], matching [%.4f, %.4f]",
             ", ".join(caches), calibration.utility.lo, calibration.utility.hi,
             calibration.matching.lo, calibration.matching.hi)
    return 0


def run_energy_terms(args: argparse.Namespace) -> int:
    import os
    import tempfile
    from pathlib import Path

    import numpy as np
    import pandas as pd

    from lightning_pipe.oracle.energy import PowerModel
    from lightning_pipe.oracle.solve import read_calibration, term_swings
    from lightning_pipe.schedules import read_schedule
    from lightning_pipe.scores.cache import load_cache
    from lightning_pipe.tables import write_table

    params = parse_params(args.params)
    levels = params.levels()
    power = PowerModel.from_mapping(params.data.get("power"), "oracle.power")
    calibration = read_calibration(args.calibration)
    roles = dict(r.split("=", 1) for r in args.roles or [])
    rows = []
    for name, (scores, oracle) in _named_files(args.sequence, 2, "--sequence").items():
        cache = load_cache(scores, levels=levels)
        schedule = read_schedule(oracle, levels)
        d_unit, m_unit = calibration.penalties(cache.D, cache.M)
        swing = term_swings(d_unit, m_unit, levels, power)
        raw = term_swings(cache.D, cache.M, levels, power)
        weights = schedule.parameters.get("weights", {})
        rows.append({
            "sequence": name, "role": roles.get(name, ""),
            "D raw swing": raw["D"], "M raw swing": raw["M"],
            "D swing": swing["D"], "M swing": swing["M"], "P swing": swing["P"],
            "λ_D·D swing": weights.get("lambda_D", np.nan) * swing["D"],
            "λ_M·M swing": weights.get("lambda_M", np.nan) * swing["M"],
            "λ_P·P swing": weights.get("lambda_P", np.nan) * swing["P"],
            "oracle mean level %": 100.0 * float(np.mean(schedule.level)),
            "oracle levels used": int(len(np.unique(schedule.level_index))),
        })
    table = pd.DataFrame(rows)
    caption = ("Energy terms per sequence: mean per-frame swing (best minus worst level) of "
               "each term, raw (score cache) and calibrated (range fitted on the training "
               f"sequences {', '.join(calibration.sequences)}, percentiles "
               f"{calibration.percentiles[0]:g}-{calibration.percentiles[1]:g}); weighted "
               "swings with the tuned weights; the oracle's mean light level. "
               + (f"Calibrated M includes the tracking risk at weight "
                  f"{calibration.risk_weight:g} (1 - p(M)/p_max, p the training sweep's "
                  "tracked share), so its swing can exceed 1."
                  if calibration.risk_weight > 0 else "Calibrated M is linear (no tracking "
                  "risk).")
               + _trust_caption(calibration))
    stem = Path(args.out_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=stem.parent, prefix=".energy-") as tmp:
        written = write_table(table, Path(tmp) / stem.name, caption=caption)
        for path in written:  # all three exist before any is published
            os.replace(path, stem.parent / path.name)
    log.info("wrote %s.{csv,md,tex}", stem)
    return 0


def _trust_caption(calibration: EnergyCalibration) -> str:
    """The energy-terms caption's sentence on the relit-trust check (``oracle.trust``)."""
    if calibration.trust_tolerance is None:
        return " No relit-trust check: every level may be chosen."
    worst: dict[float, tuple[float, str]] = {}
    for c in calibration.trust_checks:
        if c.level not in worst or c.optimistic_share > worst[c.level][0]:
            worst[c.level] = (c.optimistic_share, c.sequence)
    evidence = "; ".join(f"{100 * k:g} %: {share:.2f} ({seq})"
                         for k, (share, seq) in sorted(worst.items()))
    left_out = (", ".join(f"{100 * k:g} %" for k in calibration.untrusted)
                if calibration.untrusted else "none")
    return (f" Levels left out because relit frames tracked where the training sequences' "
            f"real recordings did not (largest share of such frames per reference level: "
            f"{evidence}; tolerance {calibration.trust_tolerance:g}): {left_out}.")


def run_figure(args: argparse.Namespace) -> int:
    from lightning_pipe.oracle.figure import plot_schedule
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import read_schedule

    params = parse_params(args.params)
    levels = params.levels()
    insets = params.block("figure")
    insets.check_known({"insets"})
    count = insets.integer("insets", minimum=1, maximum=12)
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
