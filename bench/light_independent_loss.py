# SPDX-License-Identifier: GPL-3.0-or-later
"""Frames that no light level can track: a finished main job, read.

A light schedule can win only where the light changes what the tracker sees. A frame that
stereo ORB-SLAM3 fails to track at *every* constant level, in *every* run, on the real
captures (0 %, the sequence's own recording, 100 %) and on the relit frames alike, is lost
for another reason (a textureless view, a turn into unmapped space) and no schedule can win
it back. Such a stretch still decides WRMSE: tracking is lost, the next map gets its own
frame, and one alignment over two maps costs metres, while a baseline that never gets that
far wins by tracking less (WRMSE's blind spot, ``docs/oracle.md``).

This prints, per offline sequence, the stretches of frames lost in every run of every
constant condition found (``const*``, ``real*``, ``recording``), each with its length and
where the robot stands when it starts (ground truth), and per condition the share of frames
that all of its runs lost. Runs are compared over the frames the shortest of them holds. It
runs nothing and writes nothing. Run it in the main job's directory:

    .venv/bin/python bench/light_independent_loss.py [--sequence darklab ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from lightning_pipe.evaluation.aggregate import read_states
from lightning_pipe.evaluation.metrics import OK_STATE, sustained_stretches
from lightning_pipe.trajectory import read_tum

CONSTANT_PREFIXES = ("const", "real", "recording")


def lost_everywhere(lost: np.ndarray) -> list[tuple[int, int]]:
    """Stretches [start, stop) of frames lost in every run: ``lost`` is (runs, frames)."""
    ids = sustained_stretches(np.all(lost, axis=0), min_run=1)
    return [(int(idx[0]), int(idx[-1]) + 1)
            for idx in (np.flatnonzero(ids == k) for k in range(int(ids.max(initial=-1)) + 1))]


def sequence_losses(slam_dir: Path) -> tuple[list[str], np.ndarray]:
    """(run names, lost (runs, frames)) over every constant condition's runs."""
    names, rows = [], []
    for cond in sorted(p for p in slam_dir.iterdir() if p.is_dir()):
        if not cond.name.startswith(CONSTANT_PREFIXES):
            continue
        for run in sorted(cond.glob("run*/states.csv")):
            _, states = read_states(run)
            names.append(f"{cond.name}/{run.parent.name}")
            rows.append(np.array([s != OK_STATE for s in states]))
    if not rows:
        raise SystemExit(f"{slam_dir}: no runs of a constant condition")
    frames = min(len(r) for r in rows)
    return names, np.stack([r[:frames] for r in rows])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--sequence", action="append", default=None)
    args = parser.parse_args(argv)
    slam = args.results / "slam"
    sequences = args.sequence or sorted(
        p.name for p in slam.iterdir()
        if p.is_dir() and p.name not in ("online", "vocabulary"))
    for seq in sequences:
        names, lost = sequence_losses(slam / seq)
        conditions = sorted({n.split("/")[0] for n in names})
        _, poses = read_tum(args.results / "frames" / seq / "capture.tum")
        stretches = lost_everywhere(lost)
        frames = lost.shape[1]
        total = sum(b - a for a, b in stretches)
        print(f"{seq}: {len(names)} runs of {len(conditions)} constant conditions "
              f"({', '.join(conditions)}); {total} of {frames} frames lost in every run")
        for a, b in stretches:
            xy = poses[a, :2]
            print(f"  frames {a}-{b - 1} ({b - a}): robot at x {xy[0]:.2f} y {xy[1]:.2f} m"
                  f" when it starts")
        # Per condition: the levels that do track what others lose show up as lower shares.
        per_cond = {c: np.all(lost[[i for i, n in enumerate(names) if n.startswith(c + "/")]],
                              axis=0) for c in conditions}
        frac = {c: float(v.mean()) for c, v in per_cond.items()}
        print("  share of frames lost in every run of the condition: "
              + ", ".join(f"{c} {f:.2f}" for c, f in frac.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
