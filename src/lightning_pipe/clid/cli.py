"""CLID subcommands: ``clid-train``, ``relight``, ``relight-eval``.

Heavy imports (torch, OpenCV) happen inside the commands so ``lightning-pipe --help`` stays fast.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lightning_pipe.errors import ConfigError

_PARAMS_HELP = "the clid block of config.yaml as a JSON object (defaults fill missing keys)"


def _set_threads(args: argparse.Namespace) -> None:
    import torch

    torch.set_num_threads(max(1, int(args.threads)))


def _train(args: argparse.Namespace) -> int:
    from lightning_pipe.clid.config import parse_params
    from lightning_pipe.clid.train import train_stage

    cfg = parse_params(args.params)
    _set_threads(args)
    stage, data = ("pretrain", args.mit) if args.mit else ("finetune", args.static)
    train_stage(stage, data, args.out, args.log_csv, cfg, init=args.init)
    return 0


def _relight(args: argparse.Namespace) -> int:
    from lightning_pipe.clid.config import parse_params
    from lightning_pipe.clid.infer import relight_sequence

    cfg = parse_params(args.params)
    _set_threads(args)
    relight_sequence(args.model, args.frames, args.out, cfg)
    return 0


def parse_sequence(spec: str) -> tuple[str, Path, Path, Path]:
    """``name=capture.parquet,ref000.parquet,ref100.parquet`` -> (name, capture, ref000, ref100)."""
    name, sep, paths = spec.partition("=")
    parts = [p for p in paths.split(",")] if sep else []
    if not name or len(parts) != 3 or not all(parts):
        raise ConfigError("--sequences", f"expected name=capture,ref000,ref100, got {spec!r}")
    return name, Path(parts[0]), Path(parts[1]), Path(parts[2])


def _evaluate(args: argparse.Namespace) -> int:
    from lightning_pipe.clid.config import parse_params
    from lightning_pipe.clid.report import run_evaluation

    cfg = parse_params(args.params)
    sequences = [parse_sequence(s) for s in args.sequences or []]
    names = [s[0] for s in sequences]
    if len(set(names)) != len(names):
        raise ConfigError("--sequences", "sequence names must be unique")
    _set_threads(args)
    run_evaluation(args.model, args.static, sequences, args.out_dir, args.figure, cfg)
    return 0


def parse_named_table(spec: str) -> tuple[str, Path]:
    """``name=path.csv`` -> (name, path)."""
    name, sep, path = spec.partition("=")
    if not name or not sep or not path:
        raise ConfigError("--tables", f"expected name=path, got {spec!r}")
    return name, Path(path)


def _compare(args: argparse.Namespace) -> int:
    from lightning_pipe.clid.report import write_model_comparison

    tables = dict(parse_named_table(s) for s in args.tables)
    if len(tables) != len(args.tables):
        raise ConfigError("--tables", "table names must be unique")
    write_model_comparison(tables, args.out)
    return 0


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser(
        "clid-train", parents=[common],
        help="train CLID: pre-train on MIT pairs (--mit) or fine-tune on static scenes (--static)")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--mit", help="MIT pairs table (results/ingest/mit.parquet): pre-training")
    source.add_argument("--static", help="static scenes table (results/ingest/static.parquet): "
                                         "fine-tuning, with a held-out split")
    p.add_argument("--init", help="checkpoint to start from (e.g. the pre-trained model)")
    p.add_argument("--out", required=True, help="checkpoint to write (.pt)")
    p.add_argument("--log-csv", required=True, help="training log, loss per step (.csv)")
    p.add_argument("--params", default="{}", help=_PARAMS_HELP)
    p.set_defaults(func=_train)

    p = subparsers.add_parser("relight", parents=[common],
                              help="decompose every frame of a frame table into (A, S_F)")
    p.add_argument("--model", required=True, help="CLID checkpoint")
    p.add_argument("--frames", required=True, help="frame table (results/frames/{seq}/capture.parquet)")
    p.add_argument("--out", required=True, help="decomposition table (results/relit/{seq}.parquet)")
    p.add_argument("--params", default="{}", help=_PARAMS_HELP)
    p.set_defaults(func=_relight)

    p = subparsers.add_parser(
        "relight-eval", parents=[common],
        help="relighting fidelity on held-out static scenes, sequence check, figure")
    p.add_argument("--model", required=True, help="CLID checkpoint (fine-tuned)")
    p.add_argument("--static", required=True, help="static scenes table")
    p.add_argument("--sequences", nargs="*", metavar="NAME=CAPTURE,REF000,REF100",
                   help="frame tables of a sequence's capture run and its 0 %% / 100 %% references")
    p.add_argument("--out-dir", required=True,
                   help="directory for relighting.{csv,md,tex}, relighting_pairs.csv, "
                        "relighting_sequences.{csv,md,tex}")
    p.add_argument("--figure", help="PNG of one frame relit 0..100 %% with A and S_F")
    p.add_argument("--params", default="{}", help=_PARAMS_HELP)
    p.set_defaults(func=_evaluate)

    p = subparsers.add_parser(
        "relighting-models", parents=[common],
        help="Table I of several CLID configurations side by side (clid_variants)")
    p.add_argument("--tables", nargs="+", required=True, metavar="NAME=RELIGHTING_CSV",
                   help="each configuration's relighting.csv from relight-eval, the default first")
    p.add_argument("--out", required=True, help="output stem (.csv, .md and .tex are written)")
    p.set_defaults(func=_compare)

