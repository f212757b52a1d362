# SPDX-License-Identifier: GPL-3.0-or-later
"""What the light schedules and SLAM do where the robot stands: a finished main job, read.

The inspection stops (``PathSpec.stops``) are where too much light should cost perception.
This reads a finished main job and prints, per sequence:

- the standing frames: the ground-truth step is below ``--still`` times the median step;
- each schedule's mean level on those frames and elsewhere, and its level histogram there;
- the score cache's mean M(k, k) per level on the standing frames (what the oracle sees);
- per condition: median WRMSE, tracked fraction, and the share of standing frames each run
  tracked (from its ``states.csv``).

It runs nothing and writes nothing. Run it in the main job's directory:

    .venv/bin/python bench/stop_analysis.py --sequence darklab --sequence office_loop
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from lightning_pipe.evaluation.aggregate import read_states
from lightning_pipe.schedules import read_schedule
from lightning_pipe.scores.cache import read_scores
from lightning_pipe.trajectory import read_tum


def standing_frames(positions: np.ndarray, still: float) -> np.ndarray:
    """Mask of frames whose step from the previous frame is below ``still`` × the median step
    (the first frame has no step and never counts)."""
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    mask = np.zeros(len(positions), bool)
    mask[1:] = steps < still * float(np.median(steps))
    return mask


def tracked_share(states_csv: Path, frames: np.ndarray) -> float:
    """Share of ``frames`` (frame indices) that a run reported ``OK``; NaN without any."""
    _, states = read_states(states_csv)
    index = np.loadtxt(states_csv, delimiter=",", skiprows=1, usecols=0, dtype=int, ndmin=1)
    ok = np.array([state == "OK" for state in states])
    on = np.isin(index, frames)
    return float(ok[on].mean()) if on.any() else float("nan")


def report(root: Path, seq: str, still: float) -> list[str]:
    _, poses = read_tum(root / f"results/frames/{seq}/capture.tum", what="ground truth")
    standing = standing_frames(poses[:, :3], still)
    frames = np.flatnonzero(standing)
    out = [f"## {seq}: {standing.sum()} of {len(standing)} frames standing"]
    if not frames.size:
        return out
    for name in ("oracle", "ilc"):
        path = root / f"results/schedules/{seq}/{name}.parquet"
        if not path.is_file():
            continue
        level = read_schedule(path).level
        counts = Counter(np.round(level[standing], 1).tolist())
        hist = ", ".join(f"{k:.0%}: {n}" for k, n in sorted(counts.items()))
        out.append(f"  {name}: {level[standing].mean():.0%} standing, {level[~standing].mean():.0%}"
                   f" elsewhere ({hist})")
    scores = read_scores(root / f"results/scores/{seq}.npz")
    pairs = frames[frames < len(scores.M)]
    diag = [float(scores.M[pairs, k, k].mean()) for k in range(len(scores.levels))]
    out.append("  M(k,k) standing: " + " ".join(f"{lv:.0%} {m:.3f}"
                                                for lv, m in zip(scores.levels, diag, strict=True)))
    for path in sorted((root / f"results/eval/{seq}").glob("*.json")):
        runs = json.loads(path.read_text()).get("runs", [])
        if not runs:
            continue
        wrmse = [r["WRMSE"] for r in runs if r.get("WRMSE") is not None]
        tracked = [r["tracked_fraction"] for r in runs if r.get("tracked_fraction") is not None]
        shares = [tracked_share(p, frames) for r in range(len(runs))
                  if (p := root / f"results/slam/{seq}/{path.stem}/run{r}/states.csv").is_file()]
        out.append(f"  {path.stem:16s} WRMSE {np.median(wrmse) if wrmse else float('nan'):.3f}"
                   f"  tracked {np.median(tracked) if tracked else float('nan'):.2f}"
                   f"  standing tracked [{' '.join(f'{s:.2f}' for s in shares)}]")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."), help="the main job's directory")
    parser.add_argument("--sequence", action="append", required=True)
    parser.add_argument("--still", type=float, default=0.2,
                        help="standing: step below this share of the median step")
    args = parser.parse_args(argv)
    for seq in args.sequence:
        print("\n".join(report(args.root, seq, args.still)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
