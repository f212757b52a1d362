# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: a tuning trial's SLAM repeats in one ORB-SLAM3 process against one each.

``tuning.slam_one_process`` (on by default) runs the repeats of each trial's schedule in one
engine process, reset between them (``run_slam_repeats``); off, each repeat is its own
process (``run_slam``). This times whole trials as ``tune-worker`` runs them (oracle,
render once, ``slam_repeats`` SLAM runs, scoring) on a finished main job's training
sequences, for a few fixed weight vectors, without the run cache, both ways, one after the
other, and prints seconds per trial and the per-sequence median cost and C side by side.
Run it on otherwise idle cores, in a finished main job's directory:

    nice -n 5 .venv/bin/python bench/tuning_one_process.py --root . \\
        --sequences darklab corridor_window metal_door_entry
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.evaluation.aggregate import eval_params
from lightning_pipe.oracle.energy import Weights
from lightning_pipe.oracle.solve import read_calibration
from lightning_pipe.slam.settings import slam_params
from lightning_pipe.tuning.study import (
    TrainingSequence,
    TrialContext,
    evaluate_weights,
    tuning_params,
)

# Weight vectors spread over the search space (λ_D, λ_P, λ_S; λ_M = 1): dim to bright oracles.
WEIGHTS = ((0.73, 0.01, 0.05), (1.0, 0.3, 0.5), (5.0, 2.0, 0.1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("."))
    ap.add_argument("--sequences", nargs="+", required=True)
    ap.add_argument("--repeats", type=int, default=3, help="tuning.slam_repeats")
    args = ap.parse_args()
    root = args.root
    config = yaml.safe_load((root / "config.yaml").read_text())
    seqs = [TrainingSequence(s, root / f"results/scores/{s}.npz", root / f"results/relit/{s}.parquet",
                             root / f"results/frames/{s}/capture.tum") for s in args.sequences]
    slam = slam_params({k: v for k, v in config["slam"].items()
                        if k not in ("vocabulary", "repeats", "sweep_repeats")}
                       | {"seed": config.get("seed", 0)})
    levels = np.asarray(config["levels"], dtype=np.float64)
    print(f"{len(WEIGHTS)} trials x {len(seqs)} sequences x {args.repeats} SLAM repeats, "
          "no run cache; seconds per trial (oracle, render, SLAM, scoring)")
    rows = {}
    for one_process in (False, True):
        params = tuning_params({**(config.get("tuning") or {}), "slam_repeats": args.repeats,
                                "slam_one_process": one_process})
        work = Path(tempfile.mkdtemp(prefix="lp_tuning_bench_"))
        ctx = TrialContext(seqs, levels, config["power"], slam, eval_params(config.get("evaluation") or {}),
                           root / "results/slam/vocabulary/orbvoc.txt", work, params,
                           read_calibration(root / "results/oracle/calibration.json"))
        walls, results = [], []
        for n, (d, p, s) in enumerate(WEIGHTS):
            began = time.perf_counter()
            results.append(evaluate_weights(Weights(lambda_D=d, lambda_P=p, lambda_M=1.0, lambda_S=s),
                                            ctx, n))
            walls.append(time.perf_counter() - began)
        shutil.rmtree(work, ignore_errors=True)
        name = "one_process" if one_process else "separate"
        rows[name] = walls
        for n, res in enumerate(results):
            print(f"  {name:11s} trial {n}: {walls[n]:6.1f} s  " + "  ".join(
                f"{seq}: cost {r['cost']:.3f} C {r['C']:.3f} level {r['mean_level']:.2f}"
                for seq, r in res.items()), flush=True)
    sep, one = float(np.mean(rows["separate"])), float(np.mean(rows["one_process"]))
    print(f"seconds per trial: separate {sep:.1f}, one_process {one:.1f} ({one / sep:.2f}x)")


if __name__ == "__main__":
    main()
