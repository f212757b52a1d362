# SPDX-License-Identifier: GPL-3.0-or-later
"""The oracle at other tracking-risk weights: schedules of a finished job for a given weight λ_T.

The oracle's calibrated matching score is ``M̃ − w · risk(M)`` (``oracle/risk.py``; w is
``oracle.calibration.tracking_risk.weight``), with risk(M) = 1 − p(M)/p_max and p the
**training** sequences' constant relit sweep's tracked share per M bin. This solves the
job's oracle again with w replaced by λ_T, the curve fitted by the same code on the job's
own sweep runs. Everything else is the job's: the energy's ranges, the tuned weights
(``--weights``), the power model, the exact DP. λ_T equal to the job's weight (0 for a job
from before the term) gives the job's own oracle schedule, frame for frame.

It writes one schedule per sequence (``OUT/<sequence>.parquet``, the schedule format every
stage reads) and prints each one's mean level; SLAM on them is the CLI's ``slam-render`` /
``slam-run`` / ``evaluate-condition``. Run it in the main job's directory:

    .venv/bin/python bench/tracking_risk_oracle.py --config config/paper.yaml \
        --lambda-t 3 --out /tmp/risk3
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.oracle.energy import read_weights_file
from lightning_pipe.oracle.risk import fit_tracking_curve
from lightning_pipe.oracle.solve import read_calibration, solve_sequence
from lightning_pipe.power import PowerModel
from lightning_pipe.schedules import Schedule, read_schedule, write_schedule
from lightning_pipe.scores.cache import read_scores

sys.path.insert(0, str(Path(__file__).resolve().parent))
import tracking_knee  # noqa: E402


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
    curve = fit_tracking_curve(np.concatenate([m for m, _ in samples]),
                               np.concatenate([t for _, t in samples]),
                               tracking_knee.BIN_EDGES, ", ".join(train))
    job_calibration = read_calibration(args.results / "oracle" / "calibration.json")
    calibration = dataclasses.replace(job_calibration, tracking=curve,
                                      risk_weight=args.lambda_t)
    weights = read_weights_file(args.weights or args.results / "tuning/seed0/weights.yaml")
    power = PowerModel.from_mapping(cfg.get("power", {}))
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"tracking curve (training sweep): M {[round(m, 3) for m in curve.matching]}, "
          f"tracked {[round(p, 3) for p in curve.tracked]}; the job's weight "
          f"{job_calibration.risk_weight:g}")
    for seq in args.sequence or list(sequences):
        scores = read_scores(args.results / "scores" / f"{seq}.npz")
        solution = solve_sequence(scores.D, scores.M, scores.levels, weights, power,
                                  calibration, seq)
        job = read_schedule(args.results / "schedules" / seq / "oracle.parquet")
        write_schedule(args.out / f"{seq}.parquet", Schedule(
            "oracle", job.frame_index, job.timestamp_ns, solution.indices, scores.levels,
            parameters={"lambda_T": args.lambda_t, "weights": weights.to_json(),
                        "tracking_risk": curve.to_json()}))
        level = np.asarray(scores.levels, np.float64)[solution.indices]
        same = bool(np.array_equal(solution.indices, job.level_index))
        print(f"{seq}: λ_T {args.lambda_t:g}: mean level {level.mean():.1%} "
              f"(the job's oracle {job.level.mean():.1%}; frame for frame the same: {same})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
