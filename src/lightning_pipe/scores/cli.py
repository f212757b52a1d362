"""Commands ``scores`` (the D/M cache of a sequence, or one chunk of it) and ``scores-merge``."""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from lightning_pipe.params import Params

log = logging.getLogger(__name__)

SCORES_KEYS = {"levels", "seed", "batch_frames", "scorer", "matcher"}
PARAMS_HELP = ("the scores block as JSON: levels (list), seed, batch_frames, "
               "scorer {name: stability|maps|r2d2, ...}, matcher {name: orb|mast3r, ...}; "
               "absent keys take the config schema's defaults")


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser(
        "scores", parents=[common],
        help="image-utility D (T,K) and matching M (T-1,K,K) cache of a sequence, or one chunk")
    p.add_argument("--decomposition", required=True, help="results/relit/{seq}.parquet")
    p.add_argument("--out", required=True,
                   help="results/scores/{seq}.npz (whole sequence) or "
                        "results/scores/{seq}/chunk{i}.npz (with --chunks)")
    p.add_argument("--chunk", type=int, default=0, help="which chunk, 0-based (default 0)")
    p.add_argument("--chunks", type=int, default=1, help="number of chunks (default 1: all)")
    p.add_argument("--params", default="{}", help=PARAMS_HELP)
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    p.set_defaults(func=run_scores)

    m = subparsers.add_parser("scores-merge", parents=[common],
                              help="merge all chunks of a sequence into its score cache")
    m.add_argument("--inputs", nargs="+", required=True, help="chunk files, any order")
    m.add_argument("--out", required=True, help="results/scores/{seq}.npz")
    m.add_argument("--decomposition",
                   help="also check the merge against this decomposition (frames, sha256)")
    m.set_defaults(func=run_merge)


def scores_params(text: str | None) -> Params:
    """The ``--params`` JSON over the schema's defaults: the scores block, the master seed and
    the levels (the keys the workflow passes)."""
    from lightning_pipe.params import Params, parse_json_object

    return Params.from_schema("scores", parse_json_object(text), known=SCORES_KEYS,
                              extra={"levels": "levels", "seed": "seed"})


def run_scores(args: argparse.Namespace) -> int:
    from lightning_pipe.capture import sensor_from_metadata
    from lightning_pipe.digest import file_sha256
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.scores.cache import (
        chunk_bounds,
        chunk_metadata,
        compute_chunk,
        write_scores,
    )
    from lightning_pipe.scores.matching import build_matcher
    from lightning_pipe.scores.utility import build_scorer

    params = scores_params(args.params)
    levels = params.levels()
    seed = params.integer("seed", minimum=0)
    batch = params.integer("batch_frames", minimum=1)
    table = DecompositionTable(args.decomposition)
    start, stop = chunk_bounds(len(table), args.chunk, args.chunks)
    scorer = build_scorer(params.data.get("scorer"), "scores.scorer")
    context = {"intrinsics": table.metadata.get("intrinsics"), "height": table.height,
               "width": table.width}
    matcher = build_matcher(params.data.get("matcher"), context, "scores.matcher")
    sensor = sensor_from_metadata(table.metadata, str(table.path))
    sha = file_sha256(table.path)
    log.info("%s: chunk %d/%d frames [%d, %d), %d levels, scorer %s, matcher %s",
             table.path, args.chunk, args.chunks, start, stop, len(levels), scorer.name,
             matcher.name)
    chunk = compute_chunk(table, levels, scorer, matcher, sensor, seed, start, stop, batch,
                          progress=not args.no_progress)
    chunk.meta = {**chunk_metadata(table, levels, scorer, matcher, sensor, seed, args.chunk,
                                   args.chunks, start, stop, sha), **chunk.meta}
    write_scores(args.out, chunk)
    log.info("wrote %s", args.out)
    return 0


def run_merge(args: argparse.Namespace) -> int:
    from lightning_pipe.digest import file_sha256
    from lightning_pipe.scores.cache import (
        load_cache,
        merge_chunks,
        read_scores,
        write_scores,
    )

    chunks = [read_scores(p) for p in args.inputs]
    merged = merge_chunks(chunks, args.inputs)
    if args.decomposition:
        from lightning_pipe.relight import DecompositionTable

        table = DecompositionTable(args.decomposition)
        sha = file_sha256(table.path)
        if merged.n_frames != len(table) or merged.meta["input"]["sha256"] != sha:
            from lightning_pipe.errors import InputError

            raise InputError(args.inputs[0], f"chunks were computed from another input than "
                                             f"{table.path} ({len(table)} frames)")
    write_scores(args.out, merged)
    load_cache(args.out)  # the written file must read back as a complete cache
    log.info("merged %d chunks into %s", len(chunks), args.out)
    return 0
