# SPDX-License-Identifier: GPL-3.0-or-later
"""Experiment: fine-tune a finished job's CLID on the robot's own training sequences.

CLID's ambient share on the robot's frames is wrong in a way that belongs to the scene
(docs/clid.md, "Levers measured against the ambient share"): neither other stills nor a
global map of the share fixed it. A robot with reference recordings has its own supervision,
though: the 0 % and 100 % recordings walk the sequence's path with the same poses, so every
frame of a training sequence is a scene captured at 0, 50 and 100 % (each with its own
sensor noise), in the robot's own photometry, distances and materials. This fine-tunes the
job's CLID on those triples and writes a checkpoint that ``relight-eval`` (the sequence
check, Table I) and ``bench/ambient_share.py`` read like the job's own. Evaluation sequences
are not touched, so their sequence check is out of sample.

- No gain augmentation: the sequences' ambient-to-LED ratios are what is to be learnt.
- Whole frames at the pixel density ``relight`` uses (its input pooling for frames larger
  than the stills, ``match_training_resolution``), so the network's global context sees the
  whole view, as at inference. ``--crops`` trains on crops of the stills' size at full
  resolution instead (twice the density relight uses).
- The image-level ρ calibration is refitted on the same frames (the 0 % recording as A, the
  100 % minus the 0 % recording as S, every 4th frame); the stills' split is kept, so
  Table I still uses the held-out stills.

Run it in a finished main job (two threads; 400 steps on 490 frames took 13 min on an idle
machine), then evaluate the checkpoint as the job's ``relight-eval`` does, with ``--model OUT``:

    .venv/bin/python bench/sequence_finetune.py --root JOB --train darklab corridor_window \\
        metal_door_entry --out /tmp/seqtune/results/clid/model.pt
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from lightning_pipe.clid.checkpoint import load_model, save_checkpoint
from lightning_pipe.clid.config import model_config, parse_params
from lightning_pipe.clid.data import BatchSampler, SceneSet
from lightning_pipe.clid.train import fit, fit_rho_calibration, write_log_csv
from lightning_pipe.frames import FrameTable

RECORDINGS = ("ref000", "capture", "ref100")  # in level order
CALIBRATION_EVERY = 4  # frames: the calibration's truth on every 4th kept frame


def sequence_scenes(root: Path, sequences: list[str], stride: int) -> SceneSet:
    """Every ``stride``-th frame of each sequence as a scene at the recordings' levels."""
    names: list[str] = []
    levels: list[np.ndarray] = []
    stacks: list[np.ndarray] = []
    ambient: dict[str, np.ndarray] = {}
    light: dict[str, np.ndarray] = {}
    for seq in sequences:
        tables = [FrameTable(root / f"results/frames/{seq}/{r}.parquet") for r in RECORDINGS]
        n = len(tables[0])
        for t in tables[1:]:
            if len(t) != n or not np.allclose(t.poses, tables[0].poses):
                raise SystemExit(f"{t.path}: not the same path as {tables[0].path}")
        rows = list(range(0, n, stride))
        images = [t.images(rows) for t in tables]
        lv = np.array([float(t.levels[0]) for t in tables], dtype=np.float32)
        if not (lv[0] == 0.0 and 0.0 < lv[1] < lv[2]):
            raise SystemExit(f"{seq}: recordings at levels {lv}, expected 0 < capture < 100 %")
        for j, row in enumerate(rows):
            name = f"{seq}:{row:04d}"
            names.append(name)
            levels.append(lv)
            stacks.append(np.stack([im[j] for im in images]).astype(np.float16))
            if j % CALIBRATION_EVERY == 0:
                ambient[name] = images[0][j].astype(np.float32)
                light[name] = np.clip(images[2][j] - images[0][j], 0.0, None).astype(np.float32)
        print(f"{seq}: {len(rows)} frames", flush=True)
    return SceneSet(names, levels, stacks, mixing=False, ambient_gt=ambient, light_gt=light)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, required=True, help="a finished main job")
    parser.add_argument("--train", nargs="+", required=True, metavar="SEQ",
                        help="training sequences (never an evaluation sequence)")
    parser.add_argument("--out", type=Path, required=True, help="checkpoint to write")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--lr", type=float, default=5e-4)
    parser.add_argument("--stride", type=int, default=1, help="every N-th frame")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--crops", action="store_true",
                        help="train on crops of the stills' size at full resolution")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO)
    torch.set_num_threads(args.threads)
    raw = yaml.safe_load((args.root / "config.yaml").read_text()) or {}
    cfg = parse_params(raw.get("clid") or {})
    stage = cfg["finetune"]
    model, meta = load_model(args.root / "results/clid/model.pt", expected=model_config(cfg))
    scenes = sequence_scenes(args.root, args.train, args.stride)
    crop = list(stage["crop"])
    if not args.crops:
        height, width = scenes.images[0].shape[1:3]
        scale = model.match_resolution(height, int(meta["image_size"][0]))
        print(f"whole {height}x{width} frames, U-Net input pooled {scale}x", flush=True)
        crop = [height, width]
    torch.manual_seed(args.seed)
    sampler = BatchSampler(scenes, crop, stage["batch_size"], seed=args.seed + 1)
    rows = fit(model, sampler, args.steps, args.lr, stage["weights"], cfg["loss"],
               torch.device("cpu"), "sequences")
    model.cpu()
    extra: dict[str, Any] = {k: v for k, v in meta.items()
                             if k not in ("model_config", "config", "light_colour", "format")}
    extra["rho_calibration"] = fit_rho_calibration(model, scenes, torch.device("cpu"))
    extra["lineage"] = [*meta.get("lineage", []),
                        {"stage": "sequences", "sequences": args.train, "steps": args.steps,
                         "lr": args.lr, "stride": args.stride, "seed": args.seed,
                         "crops": args.crops}]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(args.out, model, extra)
    write_log_csv(args.out.with_suffix(".csv"), rows)
    cal = extra["rho_calibration"]
    print(f"{args.steps} steps in {rows[-1]['elapsed_s']:.0f} s; reconstruction loss "
          f"{np.mean([r['rec'] for r in rows[:20]]):.4f} (first 20) -> "
          f"{np.mean([r['rec'] for r in rows[-20:]]):.4f} (last 20); ρ calibration on "
          f"{cal['scenes']} frames: a {cal['a']:.2f}, b {cal['b']:+.2f}, r {cal.get('r', float('nan')):.2f}",
          flush=True)


if __name__ == "__main__":
    main()
