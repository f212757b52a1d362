"""``lightning-pipe ingest-sequence | ingest-static | ingest-mit``: raw data -> tables."""

from __future__ import annotations

import argparse

PARAMS_HELP = "the stage's parameters as a JSON object (see docs/formats.md)"


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    seq = subparsers.add_parser(
        "ingest-sequence", parents=[common],
        help="ROS 2 MCAP bag -> frame table (+ ground-truth TUM)")
    seq.add_argument("--bag", required=True, help="input .mcap bag")
    seq.add_argument("--out", required=True, help="output frame table (.parquet)")
    seq.add_argument("--gt-tum", help="also write the ground-truth trajectory here (TUM)")
    seq.add_argument("--params", default="{}", help=PARAMS_HELP)
    seq.set_defaults(func=_run_sequence)

    static = subparsers.add_parser(
        "ingest-static", parents=[common],
        help="DNG stills of static scenes (+ EXR ground truth) -> static table")
    static.add_argument("--root", required=True, help="folder with manifest.json and scenes")
    static.add_argument("--out", required=True, help="output static table (.parquet)")
    static.add_argument("--params", default="{}", help=PARAMS_HELP)
    static.set_defaults(func=_run_static)

    mit = subparsers.add_parser(
        "ingest-mit", parents=[common],
        help="MIT Multi-Illumination EXRs (dir 0 / dir 2) -> training pairs table")
    mit.add_argument("--root", required=True, help="dataset root with one folder per scene")
    mit.add_argument("--out", required=True, help="output pairs table (.parquet)")
    mit.add_argument("--params", default="{}", help=PARAMS_HELP)
    mit.set_defaults(func=_run_mit)


def _run_sequence(args: argparse.Namespace) -> int:
    from lightning_pipe.ingest.sequence import SEQUENCE_PARAMS, SequenceParams, ingest_sequence
    from lightning_pipe.params import parse_params

    params = SequenceParams.from_json(parse_params(args.params, SEQUENCE_PARAMS))
    ingest_sequence(args.bag, args.out, args.gt_tum, params)
    return 0


def _run_static(args: argparse.Namespace) -> int:
    from lightning_pipe.ingest.static import STATIC_PARAMS, ingest_static
    from lightning_pipe.params import parse_params

    ingest_static(args.root, args.out, parse_params(args.params, STATIC_PARAMS))
    return 0


def _run_mit(args: argparse.Namespace) -> int:
    from lightning_pipe.ingest.mit import MIT_PARAMS, MitParams, ingest_mit
    from lightning_pipe.params import parse_params

    ingest_mit(args.root, args.out, MitParams.from_json(parse_params(args.params, MIT_PARAMS)))
    return 0
