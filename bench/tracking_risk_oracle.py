# SPDX-License-Identifier: GPL-3.0-or-later
"""The oracle with a tracking-risk term: schedules of a finished job for a given weight λ_T.

The oracle's matching term is linear in M up to the training sequences' 95th percentile, and
M predicts tracking with a sharp knee at 15–30 verified matches (``bench/tracking_knee.py``).
This adds, beside the linear term, the risk of losing tracking that M implies:

    V_t(k, l) += λ_T · risk(M_t,t+1(k, l)),   risk(M) = 1 − p(M) / p_max

with p the tracked share of the **training** sequences' constant relit sweep per M bin (the
knee bench's bins), made non-decreasing and interpolated linearly between bin midpoints.
Every other part is the job's: the energy calibration, the tuned weights (``--weights``),
the power model, the exact DP. λ_T = 0 gives the job's own oracle schedule, frame for frame.

It writes one schedule per sequence (``OUT/<sequence>.parquet``, the schedule format every
stage reads) and prints each one's mean level; SLAM on them is the CLI's ``slam-render`` /
``slam-run`` / ``evaluate-condition``. Run it in the main job's directory:

    .venv/bin/python bench/tracking_risk_oracle.py --config config/paper.yaml \
        --lambda-t 3 --out /tmp/risk3
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.oracle.dp import optimal_schedule
from lightning_pipe.oracle.energy import energy_terms, read_weights_file
from lightning_pipe.oracle.solve import read_calibration
from lightning_pipe.power import PowerModel
from lightning_pipe.schedules import Schedule, read_schedule, write_schedule
from lightning_pipe.scores.cache import read_scores

sys.path.insert(0, str(Path(__file__).resolve().parent))
import tracking_knee  # noqa: E402


def risk_curve(rows: list[tuple[float, float, int, float]]
               ) -> tuple[np.ndarray, np.ndarray, Callable[[np.ndarray], np.ndarray]]:
    """(bin midpoints, non-decreasing tracked share, risk(M)) from the knee bench's bins.

    risk is 1 − p(M)/p_max: 0 where the sweep tracks best, larger where it lost the map. The
    running maximum keeps it from rewarding fewer matches where a bin dips by chance."""
    if not rows:
        raise ValueError("no M bins: the training sweep has no runs")
    mid = np.array([(lo + hi) / 2 for lo, hi, _, _ in rows])
    tracked = np.maximum.accumulate(np.array([share for _, _, _, share in rows]))
    if tracked[-1] <= 0:
        raise ValueError("the training sweep never tracked: the risk is undefined")

    def risk(m: np.ndarray) -> np.ndarray:
        out: np.ndarray = 1.0 - np.interp(np.asarray(m, np.float64), mid, tracked) / tracked[-1]
        return out

    return mid, tracked, risk


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", type=Path, default=Path("config.yaml"))
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--weights", type=Path, default=None,
                        help="tuned weights (default: RESULTS/tuning/seed0/weights.yaml)")
    parser.add_argument("--lambda-t", type=float, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--sequence", action="append", default=None)
    args = parser.parse_args(argv)
    if not np.isfinite(args.lambda_t) or args.lambda_t < 0:
        parser.error(f"--lambda-t must be a finite number >= 0, got {args.lambda_t}")
    cfg = yaml.safe_load(args.config.read_text())
    sequences = cfg["sequences"]
    train = [s for s, v in sequences.items() if v["role"] == "train"]
    samples = [tracking_knee.level_samples(args.results, s) for s in train]
    rows = tracking_knee.binned(np.concatenate([m for m, _ in samples]),
                                np.concatenate([t for _, t in samples]))
    mid, tracked, risk = risk_curve(rows)
    calibration = read_calibration(args.results / "oracle" / "calibration.json")
    weights = read_weights_file(args.weights or args.results / "tuning/seed0/weights.yaml")
    power = PowerModel.from_mapping(cfg.get("power", {}))
    args.out.mkdir(parents=True, exist_ok=True)
    for seq in args.sequence or list(sequences):
        scores = read_scores(args.results / "scores" / f"{seq}.npz")
        d_unit, m_unit = calibration.penalties(scores.D, scores.M)
        unary, pairwise = energy_terms(d_unit, m_unit, scores.levels, weights, power)
        indices, _ = optimal_schedule(unary, pairwise + args.lambda_t * risk(scores.M))
        job = read_schedule(args.results / "schedules" / seq / "oracle.parquet")
        write_schedule(args.out / f"{seq}.parquet", Schedule(
            "oracle", job.frame_index, job.timestamp_ns, indices, scores.levels,
            parameters={"lambda_T": args.lambda_t, "weights": weights.to_json(),
                        "p_track": {"M": mid.tolist(), "tracked": tracked.tolist()}}))
        level = np.asarray(scores.levels, np.float64)[indices]
        print(f"{seq}: λ_T {args.lambda_t:g}: mean level {level.mean():.1%} "
              f"(the job's oracle {job.level.mean():.1%})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
