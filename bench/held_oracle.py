# SPDX-License-Identifier: GPL-3.0-or-later
"""The oracle with its level held for H frames: does OIS's frame-to-frame flicker cost SLAM?

The tuned oracle changes level on about half to two thirds of the frames (its smoothness
weight λ_S tunes to near zero), while ILC, whose commands are held, changes on 3–7 %. The
paper notes that a light cannot be commanded at the 10 Hz of the frames. This writes the
exact optimum of the same energy under the constraint that the level is constant over
blocks of H frames: a block's unary term is the sum of its frames' unary terms plus the
pairwise terms at (k, k) inside it, and consecutive blocks are joined by the pairwise term
of the frame pair at their border, so the chain DP over blocks is exact for that problem.

It reads a finished main job's score cache, calibration, tuned weights and oracle schedule
(checking that the free DP reproduces that schedule) and writes one schedule file; SLAM runs
on it with the stage's own commands (``lightning-pipe slam-render`` and ``slam-run`` on
``results/relit/{seq}.parquet``, then ``evaluate-condition``), as docs/oracle.md records:

    .venv/bin/python bench/held_oracle.py --sequence corridor_window --hold 10 --out F.parquet
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from lightning_pipe.oracle.dp import optimal_schedule, schedule_energy
from lightning_pipe.oracle.energy import PowerModel, energy_terms, read_weights_file
from lightning_pipe.oracle.solve import read_calibration
from lightning_pipe.schedules import Schedule, read_schedule, write_schedule
from lightning_pipe.scores.cache import load_cache


def block_bounds(frames: int, hold: int) -> list[tuple[int, int]]:
    """[start, stop) of each block of ``hold`` frames (the last may be shorter)."""
    if hold < 1 or frames < 1:
        raise ValueError("needs frames >= 1 and hold >= 1")
    return [(s, min(s + hold, frames)) for s in range(0, frames, hold)]


def held_chain(unary: np.ndarray, pairwise: np.ndarray, hold: int
               ) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """(block unary (B, K), block pairwise (B−1, K, K), blocks) of the held problem."""
    unary = np.asarray(unary, np.float64)
    pairwise = np.asarray(pairwise, np.float64)
    blocks = block_bounds(len(unary), hold)
    diag = np.arange(unary.shape[1])
    block_unary = np.stack([unary[a:b].sum(axis=0) + pairwise[a:b - 1][:, diag, diag].sum(axis=0)
                            for a, b in blocks])
    border = np.stack([pairwise[b - 1] for _, b in blocks[:-1]]) if len(blocks) > 1 else \
        np.zeros((0, unary.shape[1], unary.shape[1]))
    return block_unary, border, blocks


def held_schedule(unary: np.ndarray, pairwise: np.ndarray, hold: int) -> tuple[np.ndarray, float]:
    """(level index per frame, energy) of the best schedule constant over blocks of ``hold``."""
    block_unary, border, blocks = held_chain(unary, pairwise, hold)
    chosen, energy = optimal_schedule(block_unary, border)
    indices = np.repeat(chosen, [b - a for a, b in blocks])
    return indices, float(energy)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--sequence", required=True)
    parser.add_argument("--hold", type=int, default=10)
    parser.add_argument("--weights", type=Path, help="default: results/tuning/seed0/weights.yaml")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    res, seq = args.results, args.sequence
    free = read_schedule(res / "schedules" / seq / "oracle.parquet")
    weights = read_weights_file(args.weights or res / "tuning" / "seed0" / "weights.yaml")
    power = PowerModel.from_mapping(free.parameters["power"], "oracle.power")
    calibration = read_calibration(res / "oracle" / "calibration.json")
    cache = load_cache(res / "scores" / f"{seq}.npz", n_frames=len(free), levels=free.levels)
    d_unit, m_unit = calibration.penalties(cache.D, cache.M)
    unary, pairwise = energy_terms(d_unit, m_unit, free.levels, weights, power)
    free_idx, free_energy = optimal_schedule(unary, pairwise)
    if not np.array_equal(free_idx, free.level_index):
        raise SystemExit(f"{seq}: the free DP does not reproduce the job's oracle schedule "
                         "(other weights or caches?)")
    idx, energy = held_schedule(unary, pairwise, args.hold)
    if not np.isclose(schedule_energy(idx, unary, pairwise), energy):
        raise SystemExit(f"{seq}: held DP energy does not recompute")
    write_schedule(args.out, Schedule(f"oracle_hold{args.hold}", free.frame_index,
                                      free.timestamp_ns, idx, free.levels, {},
                                      {"hold_frames": args.hold, "energy": energy,
                                       "weights": weights.to_json()}))
    switches = float(np.mean(np.diff(idx) != 0)) if len(idx) > 1 else 0.0
    free_switches = float(np.mean(np.diff(free_idx) != 0)) if len(idx) > 1 else 0.0
    print(f"{seq}: hold {args.hold}: energy {energy:.3f} (free {free_energy:.3f}), mean level "
          f"{free.levels[idx].mean():.3f} (free {free.levels[free_idx].mean():.3f}), level "
          f"changes on {switches:.0%} of frames (free {free_switches:.0%})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
