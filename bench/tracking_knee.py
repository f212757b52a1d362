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
from lightning_pipe.levels import constant_name
from lightning_pipe.oracle.risk import bin_tracked_share, sweep_samples
from lightning_pipe.params import defaults
from lightning_pipe.scores.cache import read_scores

BIN_EDGES = tuple(defaults("oracle.calibration.tracking_risk")["bins"])


MIN_RUN = int(defaults("evaluation")["min_run"])


def level_samples(results: Path, seq: str, min_run: int = MIN_RUN
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(M(k, k) of each frame pair, tracked share of frame t) over every constant level that
    has runs: the samples the oracle's tracking risk is fitted on (``oracle/risk.py``; a frame
    is tracked inside a stretch of ``min_run`` OK frames, the evaluation's count)."""
    scores = read_scores(results / "scores" / f"{seq}.npz")
    runs = {}
    for level in scores.levels:  # float32 in the cache: back to its decimal
        decimal = round(float(level), 6)
        found = sorted((results / "slam" / seq / constant_name(decimal)).glob("run*/states.csv"))
        if found:
            runs[decimal] = [read_states(path)[1] for path in found]
    return sweep_samples(scores.M, scores.levels, runs, seq, min_run=min_run)


def binned(m_values: np.ndarray, tracked: np.ndarray) -> list[tuple[float, float, int, float]]:
    """(lo, hi, count, mean tracked share) per M bin of the schema's edges."""
    return bin_tracked_share(m_values, tracked, BIN_EDGES)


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
