"""Subcommands ``slam-vocab`` (train an ORB vocabulary), ``slam-render`` (a condition's frames,
once for all its repeats) and ``slam-run`` (one SLAM run)."""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import check_block, parse_json_object

log = logging.getLogger(__name__)


def cmd_vocab(args: argparse.Namespace) -> int:
    import numpy as np
    from tqdm import tqdm

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.frames import FrameTable
    from lightning_pipe.imaging import linear_to_gray8
    from lightning_pipe.slam.vocabulary import orb_descriptors, train_vocabulary, vocab_params

    params = vocab_params(parse_json_object(args.params, "slam.vocabulary"))
    # The tracker's own ORB settings (slam.orb): words trained on other pyramids or FAST
    # thresholds than the tracker extracts would describe other features.
    orb = check_block("slam.orb", parse_json_object(args.orb, "slam.orb"))  # absent: defaults
    tables = [FrameTable(p) for p in args.frames]     # opening checks every input first
    documents = []
    started = time.perf_counter()
    for table in tables:
        rows = np.arange(0, len(table), params["frame_stride"])
        if params["max_frames"] is not None and len(rows) > params["max_frames"]:
            rows = rows[np.linspace(0, len(rows) - 1, params["max_frames"]).astype(int)]
        wanted = set(rows.tolist())
        row = 0
        for _, images in tqdm(table.iter_images(), desc=f"ORB {table.path.name}",
                              unit="batch", disable=None, leave=False):
            for img in images:
                if row in wanted:
                    documents.append(orb_descriptors(
                        linear_to_gray8(img), n_features=params["features_per_frame"],
                        scale_factor=orb["scale_factor"], n_levels=orb["n_levels"],
                        fast_threshold=orb["ini_th_fast"]))
                row += 1
    extract_s = time.perf_counter() - started
    n_desc = sum(len(d) for d in documents)
    if n_desc < params["branching"]:
        raise ConfigError("slam.vocabulary", f"the frames gave only {n_desc} ORB descriptors: "
                                             "too few to train a vocabulary")
    log.info("training a k=%d L=%d vocabulary on %d descriptors from %d frames",
             params["branching"], params["depth"], n_desc, len(documents))
    started = time.perf_counter()
    vocab = train_vocabulary(documents, params["branching"], params["depth"],
                             params["iterations"], params["seed"])
    train_s = time.perf_counter() - started
    vocab.write(args.out)
    summary = {"params": params, "frames": len(documents), "descriptors": int(n_desc),
               "nodes": vocab.num_nodes, "words": vocab.num_words,
               "extract_s": round(extract_s, 2), "train_s": round(train_s, 2),
               "inputs": [str(p) for p in args.frames]}
    log.info("vocabulary: %d words, trained in %.1f s", vocab.num_words, train_s)
    if args.summary:
        write_text_atomic(args.summary, json.dumps(summary, indent=2) + "\n")
    return 0


def _source(args: argparse.Namespace):
    """The run's frame source from --frames, or --decomposition with --schedule."""
    from lightning_pipe.slam.sources import open_source

    if (args.frames is None) == (args.decomposition is None):
        raise ConfigError("slam", "give --frames, or --decomposition with --schedule")
    if args.decomposition is not None and args.schedule is None:
        raise ConfigError("slam", "--decomposition needs --schedule")
    if args.frames is not None and args.schedule is not None:
        raise ConfigError("slam", "--frames plays a recording as it is: it takes no --schedule")
    return open_source(frames=args.frames, decomposition=args.decomposition,
                       schedule=args.schedule)


def cmd_render(args: argparse.Namespace) -> int:
    from lightning_pipe.atomic import refuse_overwriting_inputs
    from lightning_pipe.slam.runner import render_condition
    from lightning_pipe.slam.settings import slam_params

    params = slam_params(parse_json_object(args.params, "slam"))
    source = _source(args)
    refuse_overwriting_inputs([p for p in (args.frames, args.decomposition, args.schedule)
                               if p is not None], [args.out], file_outputs=False)
    frames = render_condition(source, args.out, params)
    log.info("rendered %d frames (%s) into %s", len(source),
             "stereo" if frames.right is not None else "left camera", args.out)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from lightning_pipe.slam.runner import run_slam
    from lightning_pipe.slam.settings import slam_params

    params = slam_params(parse_json_object(args.params, "slam"))
    if args.repeat < 0:
        raise ConfigError("slam.repeats", "--repeat must be >= 0")
    source = _source(args)
    status = run_slam(source, args.out, params, repeat=args.repeat, vocab=args.vocab,
                      rendered=args.rendered)
    print(json.dumps({k: status[k] for k in ("ok", "reason", "frames_ok", "frames_total")}))
    return 0     # a failed run is a result (status.json), not a failed command


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("slam-vocab", parents=[common],
                              help="train a DBoW2 ORB vocabulary (ORBvoc text format) from frames")
    p.add_argument("--frames", nargs="+", required=True, type=Path,
                   help="frame tables (results/frames/{seq}/{rec}.parquet)")
    p.add_argument("--out", required=True, type=Path, help="vocabulary text file to write")
    p.add_argument("--summary", type=Path, help="also write training statistics (JSON)")
    p.add_argument("--params", help="slam.vocabulary block as a JSON object")
    p.add_argument("--orb", help="slam.orb block as a JSON object (the tracker's ORB settings; "
                                 "default: the schema's)")
    p.set_defaults(func=cmd_vocab)

    p = subparsers.add_parser("slam-run", parents=[common],
                              help="one SLAM run of a condition -> run directory")
    p.add_argument("--frames", type=Path, help="frame table played as recorded")
    p.add_argument("--decomposition", type=Path, help="decomposition table (results/relit)")
    p.add_argument("--schedule", type=Path, help="schedule Parquet driving the decomposition")
    p.add_argument("--vocab", type=Path, help="ORB vocabulary (trained or ORBvoc.txt)")
    p.add_argument("--out", required=True, type=Path,
                   help="run directory to write (results/slam/{seq}/{sched}/run{r})")
    p.add_argument("--repeat", type=int, default=0, help="repeat index r (recorded; every repeat sees the same frames)")
    p.add_argument("--rendered", type=Path,
                   help="the condition's frames from slam-render (checked against the input)")
    p.add_argument("--params", help="slam block as a JSON object")
    p.set_defaults(func=cmd_run)

    p = subparsers.add_parser("slam-render", parents=[common],
                              help="render a condition's 8-bit frames once for all its repeats")
    p.add_argument("--frames", type=Path, help="frame table played as recorded")
    p.add_argument("--decomposition", type=Path, help="decomposition table (results/relit)")
    p.add_argument("--schedule", type=Path, help="schedule Parquet driving the decomposition")
    p.add_argument("--out", required=True, type=Path,
                   help="directory to write (results/slam/{seq}/{sched}/rendered)")
    p.add_argument("--params", help="slam block as a JSON object")
    p.set_defaults(func=cmd_render)
