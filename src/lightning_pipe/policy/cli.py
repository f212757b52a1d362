"""``lightning-pipe`` subcommands of the ILC policy stage.

policy-tuples -> policy-train -> rollout (offline replay -> schedule) / rollout-online
(closed loop in the simulator -> MCAP bag) -> policy-evaluate; export-onnx for deployment;
policy-figure for the paper's Fig. 5. Every command takes the config block ``policy`` as
``--params JSON`` (with the top-level ``levels`` merged in) and checks it first.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import parse_json_object


def _params(args: argparse.Namespace):
    from lightning_pipe.policy.params import PolicyParams

    return PolicyParams.from_json(parse_json_object(args.params, "policy"))


def _torch_threads(args: argparse.Namespace) -> None:
    import torch

    torch.set_num_threads(max(1, int(args.threads)))


def _write_json(path: str | Path, payload: Any) -> None:
    from lightning_pipe.atomic import write_text_atomic

    write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=True, default=float) + "\n")


def cmd_tuples(args: argparse.Namespace) -> int:
    from lightning_pipe.policy.data import SequenceSource, oracle_energy, write_tuples

    params = _params(args)
    sources = [SequenceSource(name, Path(d), Path(s)) for name, d, s in args.sequence]
    energies = None
    if args.scores:
        caches = dict(args.scores)
        unknown = sorted(set(caches) - {s.name for s in sources})
        if len(caches) != len(args.scores) or unknown:
            raise ConfigError("--scores", f"names must be the --sequence names, once each; "
                                          f"got {[n for n, _ in args.scores]}")
        missing = [s.name for s in sources if s.name not in caches]
        if missing:
            raise ConfigError("--scores", f"no score cache for sequences {missing}")
        energies = {s.name: oracle_energy(s.schedule, caches[s.name], s.decomposition,
                                          params.levels) for s in sources}
    elif params.targets == "held_regret":
        raise ConfigError("policy.targets", "held_regret needs the oracle's energy: give "
                                            "--scores NAME CACHE for every sequence")
    write_tuples(args.out, sources, params, energies=energies, frame_rate_hz=args.frame_rate_hz)
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from lightning_pipe.policy.train import train_policy

    params = _params(args)
    _torch_threads(args)
    summary = train_policy(args.tuples, args.clid, params, args.out, args.log_csv)
    if args.summary:
        _write_json(args.summary, summary)
    return 0


def _controller(args: argparse.Namespace, params):
    from lightning_pipe.policy.controller import Controller, OnnxController

    if args.backend == "onnx":
        controller = OnnxController(args.model, threads=max(1, int(args.threads)))
        controller.check_config(params, args.model)
        return controller
    _torch_threads(args)
    return Controller.from_checkpoint(args.model, params)


def cmd_rollout(args: argparse.Namespace) -> int:
    from lightning_pipe.digest import file_sha256
    from lightning_pipe.policy.rollout import replay_offline

    params = _params(args)
    controller = _controller(args, params)
    replay_offline(args.decomposition, controller.decide, params, args.out,
                   extra_metadata={"model": str(args.model), "backend": args.backend,
                                   "model_sha256": file_sha256(args.model)},
                   frame_rate_hz=args.frame_rate_hz)
    return 0


def cmd_online(args: argparse.Namespace) -> int:
    from lightning_pipe.policy.online import OnlineRun, run_online
    from lightning_pipe.power import PowerModel

    params = _params(args)
    run = OnlineRun.from_args(args.scenario, args.seed, parse_json_object(args.sim_params, "--sim-params"))
    power = PowerModel.from_mapping(parse_json_object(args.power, "power")).to_json()
    controller = _controller(args, params) if args.model is not None else None
    summary = run_online(run, params, controller, args.fixed_level, args.out, args.trace,
                         args.insets, power=power)
    if args.summary:
        _write_json(args.summary, summary)
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from lightning_pipe.oracle.energy import Weights, read_weights_file
    from lightning_pipe.policy.evaluate import evaluate_policy
    from lightning_pipe.power import PowerModel

    params = _params(args)
    weights = (read_weights_file(args.weights) if args.weights is not None
               else Weights.from_mapping(parse_json_object(args.weights_json, "--weights-json"),
                                         key="--weights-json"))
    power = PowerModel.from_mapping(parse_json_object(args.power, "power"))
    _torch_threads(args)
    report = evaluate_policy(params, args.policy_schedule, args.oracle_schedule, args.scores,
                             weights, power, args.tuples, args.model)
    _write_json(args.out, report)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from lightning_pipe.policy.controller import export_onnx

    params = _params(args)
    _torch_threads(args)
    info = export_onnx(args.model, args.out, params)
    if args.summary:
        _write_json(args.summary, info)
    return 0


def cmd_figure(args: argparse.Namespace) -> int:
    from lightning_pipe.policy.online import figure_from_files

    traces = {}
    for item in args.trace:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ConfigError("--trace", f"expected NAME=CSV, got {item!r}")
        traces[name] = Path(path)
    figure_from_files(args.out, traces, args.insets, args.count, args.title)
    return 0


def _frame_rate(text: str) -> float:
    """A positive, finite frame rate in Hz (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number of Hz, got {text!r}")
    return value


def _add_frame_rate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--frame-rate-hz", type=_frame_rate,
                   help="the frame rate the decision interval is for "
                        "(policy.online.frame_rate_hz): a recording at another rate is refused")


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    params_help = "the config block 'policy' as JSON, with the top-level 'levels' merged in"

    p = subparsers.add_parser("policy-tuples", parents=[common],
                              help="behaviour-cloning tuples (I_t at k*_{t-Δ}, k*_{t-Δ}) -> k*_t "
                                   "from oracle schedules")
    p.add_argument("--sequence", nargs=3, action="append", required=True,
                   metavar=("NAME", "DECOMPOSITION", "SCHEDULE"),
                   help="a training sequence: name, results/relit/{seq}.parquet, "
                        "results/schedules/{seq}/oracle.parquet (repeat per sequence)")
    p.add_argument("--scores", nargs=2, action="append", metavar=("NAME", "SCORES"),
                   help="a sequence's score cache (results/scores/{seq}.npz): the tuples then "
                        "carry each level's regret under the oracle's energy (repeat per "
                        "sequence; needed by policy.targets: held_regret)")
    p.add_argument("--out", required=True, help="tuple table, e.g. results/policy/tuples.parquet")
    p.add_argument("--params", default="{}", help=params_help)
    _add_frame_rate(p)
    p.set_defaults(func=cmd_tuples)

    p = subparsers.add_parser("policy-train", parents=[common],
                              help="train ILC (CLID encoder + MLP head) by behaviour cloning")
    p.add_argument("--tuples", required=True, help="tuple table from policy-tuples")
    p.add_argument("--clid", required=True, help="CLID checkpoint whose encoder ILC reuses")
    p.add_argument("--out", required=True, help="policy checkpoint, e.g. results/policy/model.pt")
    p.add_argument("--log-csv", required=True, help="per-epoch training log CSV")
    p.add_argument("--summary", help="training summary JSON (parameters, size, time)")
    p.add_argument("--params", default="{}", help=params_help)
    p.set_defaults(func=cmd_train)

    p = subparsers.add_parser("rollout", parents=[common],
                              help="offline replay of ILC on a recorded sequence -> schedule")
    p.add_argument("--model", required=True, help="policy checkpoint (or .onnx with --backend onnx)")
    p.add_argument("--backend", choices=("torch", "onnx"), default="torch")
    p.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    p.add_argument("--out", required=True, help="results/schedules/{seq}/ilc.parquet")
    p.add_argument("--params", default="{}", help=params_help)
    _add_frame_rate(p)
    p.set_defaults(func=cmd_rollout)

    p = subparsers.add_parser("rollout-online", parents=[common],
                              help="closed loop in the simulator, recorded as an MCAP bag")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--model", help="policy checkpoint: ILC commands the light")
    who.add_argument("--fixed-level", type=float, help="fixed light level baseline, e.g. 0 or 1")
    p.add_argument("--backend", choices=("torch", "onnx"), default="torch")
    p.add_argument("--scenario", required=True,
                   help="simulator scenario of the run (one kept out of training)")
    p.add_argument("--seed", type=int, default=0, help="scenario variant (scene and path)")
    p.add_argument("--sim-params", default="{}",
                   help="the simulator's sequence settings as JSON, as for simulate-sequence "
                        "(width, height, stereo, frames, sensor, topics, ...)")
    p.add_argument("--out", required=True, help="results/online/{run}/{ilc,fixed000,fixed100}.mcap")
    p.add_argument("--trace", required=True, help="level trace CSV written alongside")
    p.add_argument("--insets", help="NPZ of small frames at decision times (for policy-figure)")
    p.add_argument("--summary", help="run summary JSON (frames, decisions, mean light, power)")
    p.add_argument("--power", default="{}",
                   help="the config block 'power' as JSON {slope, intercept}")
    p.add_argument("--params", default="{}", help=params_help)
    p.set_defaults(func=cmd_online)

    p = subparsers.add_parser("policy-evaluate", parents=[common],
                              help="policy vs oracle on a held-out sequence -> JSON")
    p.add_argument("--policy-schedule", required=True, help="results/schedules/{seq}/ilc.parquet")
    p.add_argument("--oracle-schedule", required=True, help="results/schedules/{seq}/oracle.parquet")
    p.add_argument("--scores", required=True, help="results/scores/{seq}.npz")
    w = p.add_mutually_exclusive_group(required=True)
    w.add_argument("--weights", help="the oracle's energy weights file (JSON/YAML, e.g. the "
                                     "tuned results/tuning/seed{s}/weights.yaml, or fixed_weights.yaml)")
    w.add_argument("--weights-json", help="the same weights inline: {lambda_D, lambda_P, "
                                          "lambda_M, lambda_S}")
    p.add_argument("--power", default="{}",
                   help="the config block 'power' as JSON {slope, intercept} (default: the "
                        "paper's LED)")
    p.add_argument("--tuples", help="held-out tuple table for teacher-forced accuracy per stride")
    p.add_argument("--model", help="policy checkpoint (needed with --tuples)")
    p.add_argument("--out", required=True, help="results/policy/eval/{seq}.json")
    p.add_argument("--params", default="{}", help=params_help)
    p.set_defaults(func=cmd_evaluate)

    p = subparsers.add_parser("export-onnx", parents=[common],
                              help="export the policy to ONNX for deployment")
    p.add_argument("--model", required=True, help="policy checkpoint")
    p.add_argument("--out", required=True, help="e.g. results/policy/ilc.onnx")
    p.add_argument("--summary", help="export summary JSON")
    p.add_argument("--params", default="{}", help=params_help)
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser("policy-figure", parents=[common],
                              help="Fig. 5: ILC's level over time vs fixed baselines, with insets")
    p.add_argument("--trace", action="append", required=True, metavar="NAME=CSV",
                   help="a level trace (ilc, fixed000, fixed100, ...); repeat")
    p.add_argument("--insets", help="insets NPZ from rollout-online")
    p.add_argument("--count", type=int, default=3, help="number of inset frames")
    p.add_argument("--title", default="")
    p.add_argument("--out", required=True, help="results/figures/ilc_{run}.png")
    p.set_defaults(func=cmd_figure)
