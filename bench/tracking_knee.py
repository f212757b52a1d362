# SPDX-License-Identifier: GPL-3.0-or-later
"""Does the matching score predict tracking, and where is the tracker's knee? A finished job, read.

The oracle's matching term is linear in M, the verified matches to the next frame over 500,
from 0 to the training sequences' 95th percentile (``oracle/solve.py``). What SLAM needs is
not linear: below some number of matches the tracker loses the map, above it more matches
buy accuracy at a much lower rate. This measures that curve on the job's own runs.

For every constant level k and frame t of each sequence it takes M(k, k) of the pair
(t, t + 1) from the score cache and the share of that level's relit SLAM runs (``constNNN``)
in the tracking state at t, pools them per role (train, eval), and prints the tracked share
per M bin. It then names the **knee**: the upper edge of the first bin, fitted on the
training sequences only, from which every bin is tracked in at least ``--tracked`` of the
runs. Per sequence it prints the tracked share below and above the knee.

It runs nothing and writes nothing. Run it in the main job's directory:

    .venv/bin/python bench/tracking_knee.py --config config/paper.yaml
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.evaluation.aggregate import read_states
from lightning_pipe.evaluation.metrics import OK_STATE
from lightning_pipe.levels import constant_name
from lightning_pipe.scores.cache import read_scores

BIN_EDGES = (0.0, 0.01, 0.02, 0.03, 0.04, 0.06, 0.08, 0.12, 0.2, 1.0)


def tracked_share(run_dirs: list[Path], frames: int) -> np.ndarray:
    """Per frame, the share of runs in the tracking state (a run's missing tail counts lost)."""
    ok = np.zeros((len(run_dirs), frames))
    for i, run in enumerate(run_dirs):
        _, states = read_states(run / "states.csv")
        flags = np.array([s == OK_STATE for s in states[:frames]], float)
        ok[i, :len(flags)] = flags
    return ok.mean(axis=0)


def level_samples(results: Path, seq: str) -> tuple[np.ndarray, np.ndarray]:
    """(M(k, k) of each frame pair, tracked share of frame t) over every constant level."""
    scores = read_scores(results / "scores" / f"{seq}.npz")
    m_values, tracked = [], []
    for k, level in enumerate(scores.levels):  # float32 in the cache: back to its decimal
        runs = sorted((results / "slam" / seq / constant_name(round(float(level), 6)))
                      .glob("run*/states.csv"))
        if not runs:
            continue
        diagonal = scores.M[:, k, k]
        m_values.append(diagonal)
        tracked.append(tracked_share([r.parent for r in runs], len(diagonal)))
    return np.concatenate(m_values), np.concatenate(tracked)


def binned(m_values: np.ndarray, tracked: np.ndarray) -> list[tuple[float, float, int, float]]:
    """(lo, hi, count, mean tracked share) per M bin (bins without samples left out)."""
    rows = []
    for lo, hi in zip(BIN_EDGES[:-1], BIN_EDGES[1:], strict=True):
        inside = (m_values > lo) & (m_values <= hi) if lo > 0 else m_values <= hi
        if inside.any():
            rows.append((lo, hi, int(inside.sum()), float(tracked[inside].mean())))
    return rows


def knee(rows: list[tuple[float, float, int, float]], threshold: float) -> float | None:
    """The upper edge of the first bin from which every bin's tracked share is >= threshold."""
    for i, row in enumerate(rows):
        if all(r[3] >= threshold for r in rows[i:]):
            return row[1]
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", type=Path, default=Path("config.yaml"))
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--tracked", type=float, default=0.95,
                        help="the tracked share that defines the knee (default 0.95)")
    args = parser.parse_args(argv)
    sequences = yaml.safe_load(args.config.read_text())["sequences"]
    samples = {seq: level_samples(args.results, seq) for seq in sequences}
    fitted = None
    for role in ("train", "eval"):
        names = [s for s, v in sequences.items() if v["role"] == role]
        if not names:
            continue
        rows = binned(np.concatenate([samples[s][0] for s in names]),
                      np.concatenate([samples[s][1] for s in names]))
        print(f"## {role} ({', '.join(names)})")
        print("| M bin | matches (of 500) | frame-levels | tracked share |")
        print("|---|---|---|---|")
        for lo, hi, n, share in rows:
            print(f"| {lo:.2f}-{hi:.2f} | {lo * 500:.0f}-{hi * 500:.0f} | {n} | {share:.3f} |")
        if role == "train":
            fitted = knee(rows, args.tracked)
            print(f"\nknee (training only, tracked >= {args.tracked}): M = {fitted}")
    if fitted is not None:
        print(f"\n| sequence | role | tracked below M {fitted} | tracked at or above |")
        print("|---|---|---|---|")
        for seq, (m_values, tracked) in samples.items():
            low = tracked[m_values < fitted]
            high = tracked[m_values >= fitted]
            print(f"| {seq} | {sequences[seq]['role']} | "
                  f"{low.mean() if low.size else float('nan'):.2f} | "
                  f"{high.mean() if high.size else float('nan'):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
