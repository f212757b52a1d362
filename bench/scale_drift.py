"""Diagnostic: how far a SLAM run's map scale drifts along the sequence.

Aligns each third of a run's trajectory to the ground truth on its own (Sim(3), Umeyama, as
``evo_ape -as`` would) and prints the three scales and ATEs beside those of the whole
trajectory. A monocular map whose scale drifts shows thirds with very different scales and
small per-third ATEs, but a large whole-trajectory ATE: the drift, not the image, then
decides WRMSE.

    .venv/bin/python bench/scale_drift.py --gt results/frames/office_loop/capture.tum \\
        --runs results/slam/office_loop/oracle/run*
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from lightning_pipe.evaluation.aggregate import read_gt
from lightning_pipe.evaluation.metrics import associate, path_length, umeyama
from lightning_pipe.trajectory import read_tum


def piece_fits(gt_t: np.ndarray, gt_xyz: np.ndarray, est_t: np.ndarray, est_xyz: np.ndarray,
               pieces: int = 3) -> list[tuple[float, float]]:
    """(scale, ATE) of each of ``pieces`` consecutive parts, then of the whole."""
    gi, ei = associate(gt_t, est_t, 0.01)
    n = len(ei)
    bounds = [(n * i // pieces, n * (i + 1) // pieces) for i in range(pieces)] + [(0, n)]
    out = []
    for lo, hi in bounds:
        fit = umeyama(est_xyz[ei[lo:hi]], gt_xyz[gi[lo:hi]], with_scale=True)
        if fit is None:
            out.append((float("nan"), float("nan")))
            continue
        r, t, s = fit
        aligned = s * est_xyz[ei[lo:hi]] @ r.T + t
        out.append((s, float(np.sqrt(np.mean(np.sum((aligned - gt_xyz[gi[lo:hi]]) ** 2, 1))))))
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gt", required=True, type=Path, help="ground truth TUM file")
    ap.add_argument("--runs", required=True, nargs="+", type=Path, help="SLAM run directories")
    args = ap.parse_args(argv)
    gt_t, gt_xyz = read_gt(args.gt)
    print(f"ground truth path {path_length(gt_xyz):.1f} m")
    for run in args.runs:
        est_t, est = read_tum(run / "trajectory.tum")
        fits = piece_fits(gt_t, gt_xyz, est_t, est[:, :3])
        names = ("1/3", "2/3", "3/3", "whole")
        cells = " | ".join(f"{name} s {s:7.2f} ATE {a:5.2f}"
                           for name, (s, a) in zip(names, fits, strict=True))
        print(f"{run}: {len(est_t)} poses | {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
