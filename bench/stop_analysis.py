# SPDX-License-Identifier: GPL-3.0-or-later
"""What the light schedules and SLAM do where the robot stands: a finished main job, read.

The inspection stops (``PathSpec.stops``) are where too much light should cost perception.
This reads a finished main job and prints, per sequence:

- the standing frames: the ground-truth step is below ``--still`` times the median step;
- each schedule's mean level on those frames and elsewhere, and its level histogram there;
- the score cache's mean M(k, k) per level on the standing frames (what the oracle sees);
- per condition: median WRMSE, tracked fraction, and the share of standing frames each run
  tracked (from its ``states.csv``).

``--online RUN`` does the same for an online run (Table III): the standing frames of its
ground truth, ILC's commanded level there and elsewhere, and per condition (fixed 0 %, ILC,
fixed 100 %, then any other fixed level run by name) the median C and WRMSE, the tracked
fraction and each run's tracked share of the standing frames.

It runs nothing and writes nothing. Run it in the main job's directory:

    .venv/bin/python bench/stop_analysis.py --sequence darklab --sequence office_loop \
        --online kitchen_loop --online dark_hall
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

ONLINE_TABLE = ("fixed000", "ilc", "fixed100")  # Table III's conditions, in its order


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


def run_median(runs: list[dict], key: str) -> float:
    """Median of ``key`` over the runs that have it; NaN when none has."""
    values = [r[key] for r in runs if r.get(key) is not None]
    return float(np.median(values)) if values else float("nan")


def level_line(name: str, level: np.ndarray, standing: np.ndarray) -> str:
    """A schedule's mean level on the standing frames and elsewhere, and its histogram there."""
    counts = Counter(np.round(level[standing], 1).tolist())
    hist = ", ".join(f"{k:.0%}: {n}" for k, n in sorted(counts.items()))
    return (f"  {name}: {level[standing].mean():.0%} standing, {level[~standing].mean():.0%}"
            f" elsewhere ({hist})")


def condition_lines(eval_dir: Path, slam_dir: Path, frames: np.ndarray,
                    conditions: list[str] | None = None) -> list[str]:
    """Per condition (an evaluation JSON in ``eval_dir``): median C and WRMSE, median tracked
    fraction, and each run's tracked share of ``frames`` (``slam_dir/{cond}/run{r}``)."""
    paths = ([eval_dir / f"{c}.json" for c in conditions] if conditions
             else sorted(eval_dir.glob("*.json")))
    out = []
    for path in paths:
        runs = json.loads(path.read_text()).get("runs", []) if path.is_file() else []
        if not runs:
            continue
        shares = [tracked_share(p, frames) for r in range(len(runs))
                  if (p := slam_dir / path.stem / f"run{r}" / "states.csv").is_file()]
        out.append(f"  {path.stem:16s} C {run_median(runs, 'C'):.2f}"
                   f"  WRMSE {run_median(runs, 'WRMSE'):.3f}"
                   f"  tracked {run_median(runs, 'tracked_fraction'):.2f}"
                   f"  standing tracked [{' '.join(f'{s:.2f}' for s in shares)}]")
    return out


def online_report(root: Path, run: str, still: float) -> list[str]:
    """The standing frames of online run ``run``, ILC's level there, and SLAM per condition."""
    base = root / f"results/online/{run}"
    _, poses = read_tum(base / "ilc.tum", what="ground truth")
    standing = standing_frames(poses[:, :3], still)
    frames = np.flatnonzero(standing)
    out = [f"## online {run}: {standing.sum()} of {len(standing)} frames standing"]
    if not frames.size:
        return out
    table = np.genfromtxt(base / "ilc_levels.csv", delimiter=",", names=True)
    level = np.asarray(table["level"], dtype=float)[: len(standing)]
    out.append(level_line("ilc", level, standing[: len(level)]))
    eval_dir = root / f"results/eval/online/{run}"
    # The table's three conditions first, then any other fixed level someone ran by name
    # (e.g. `snakemake results/eval/online/dark_hall/fixed030.json`: where the floor lies).
    others = sorted(p.stem for p in eval_dir.glob("*.json") if p.stem not in ONLINE_TABLE)
    out += condition_lines(eval_dir, root / f"results/slam/online/{run}", frames,
                           [*ONLINE_TABLE, *others])
    return out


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
        out.append(level_line(name, read_schedule(path).level, standing))
    scores = read_scores(root / f"results/scores/{seq}.npz")
    pairs = frames[frames < len(scores.M)]
    diag = [float(scores.M[pairs, k, k].mean()) for k in range(len(scores.levels))]
    out.append("  M(k,k) standing: " + " ".join(f"{lv:.0%} {m:.3f}"
                                                for lv, m in zip(scores.levels, diag, strict=True)))
    out += condition_lines(root / f"results/eval/{seq}", root / f"results/slam/{seq}",
                           frames)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."), help="the main job's directory")
    parser.add_argument("--sequence", action="append", default=[])
    parser.add_argument("--online", action="append", default=[], help="an online run's name")
    parser.add_argument("--still", type=float, default=0.2,
                        help="standing: step below this share of the median step")
    args = parser.parse_args(argv)
    if not args.sequence and not args.online:
        parser.error("name at least one --sequence or --online run")
    for seq in args.sequence:
        print("\n".join(report(args.root, seq, args.still)))
    for run in args.online:
        print("\n".join(online_report(args.root, run, args.still)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
