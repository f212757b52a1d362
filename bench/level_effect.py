# SPDX-License-Identifier: GPL-3.0-or-later
"""Does the light level change SLAM accuracy on a sequence? A finished main job, read.

Table II asks whether OIS's median WRMSE is at or below both fixed baselines. That verdict
means something only where the level changes accuracy. Where every level from some point up
tracks every frame and their WRMSEs differ no more than repeats of one level do, the verdict
is a draw between equal distributions: a schedule's median lands below the 100 % median about
half the time, whatever it does.

Per offline sequence this prints:

- **level effect**: over the constant levels whose every run tracked every frame, the spread
  of the per-level mean WRMSE (between levels) against the spread of repeats of one level
  (within), their ratio F (one-way ANOVA, the same number of runs from each level; F near 1:
  no level effect), and the least-squares trend of WRMSE per 100 % of light;
- **pool**: for OIS, ILC and the real captures, the share of (run, pool run) pairs in which
  the schedule's run is lower than a run of those fully tracked constant levels (0.5: like
  a level picked at random from them);
- **switching**: the share of frames at which OIS and ILC change level, and the tracked map
  points of each OIS frame relative to the constant runs at the same level and frame
  (binned by the level step into that frame: relit frame t at level k is the same image in
  both, so the ratio isolates what the previous frames' levels did to the map).

It runs nothing and writes nothing. Run it in the main job's directory:

    .venv/bin/python bench/level_effect.py [--sequence corridor_window ...]
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lightning_pipe.evaluation.aggregate import read_condition
from lightning_pipe.evaluation.metrics import OK_STATE
from lightning_pipe.report.slam_tables import run_wrmse, share_better
from lightning_pipe.schedules import read_schedule

FULL = 0.999  # a run "tracked every frame" from this tracked fraction up
COMPARED = ("oracle", "ilc", "captured_oracle", "captured_ilc", "recording", "real100")
STEP_BINS = ((0, 0, "0"), (1, 1, "0.1"), (2, 3, "0.2-0.3"), (4, 10, ">=0.4"))


@dataclass(frozen=True)
class LevelEffect:
    levels: tuple[int, ...]   # percent
    mean: float
    between_sd: float
    within_sd: float
    f_ratio: float
    trend_per_100: float


def fully_tracked_levels(conditions: Mapping[str, Mapping]) -> dict[int, list[float]]:
    """{percent: run WRMSEs} of the ``constNNN`` conditions whose every run tracked every frame."""
    out = {}
    for name, cond in conditions.items():
        if not (name.startswith("const") and name[5:].isdigit()):
            continue
        runs = cond["runs"]
        if runs and all((r.get("tracked_fraction") or 0.0) >= FULL for r in runs):
            out[int(name[5:])] = run_wrmse(cond)
    return dict(sorted(out.items()))


def level_effect(groups: Mapping[int, Sequence[float]]) -> LevelEffect:
    """One-way ANOVA of WRMSE by level, on the same number of runs (the fewest) per level."""
    n = min(len(v) for v in groups.values()) if groups else 0
    if len(groups) < 3 or n < 2:
        raise ValueError("needs at least 3 levels with at least 2 runs each")
    levels = np.array(list(groups), dtype=float)
    runs = np.array([list(v)[:n] for v in groups.values()], dtype=float)
    means = runs.mean(axis=1)
    within = float(np.sqrt(runs.var(axis=1, ddof=1).mean()))
    between = float(means.std(ddof=1))
    f_ratio = n * between**2 / within**2 if within > 0 else float("inf")
    trend = float(np.polyfit(levels / 100.0, means, 1)[0])
    return LevelEffect(tuple(int(v) for v in levels), float(means.mean()), between, within,
                       float(f_ratio), trend)


def switch_share(level_index: np.ndarray) -> float:
    """Share of frames (after the first) whose level differs from the previous frame's."""
    idx = np.asarray(level_index)
    return float(np.mean(np.diff(idx) != 0)) if len(idx) > 1 else 0.0


def point_ratio_by_step(level_index: np.ndarray, runs: Sequence[tuple[np.ndarray, np.ndarray]],
                        constant_points: Mapping[int, np.ndarray]) -> dict[str, tuple[float, int]]:
    """{step bin: (median ratio, frames)} of a schedule's tracked points to the constant runs'.

    ``runs``: (tracked points, OK mask) per run of the schedule; ``constant_points``: the
    median tracked points per frame of the constant runs at each level index. Frames the
    schedule's run did not track, or the constant runs tracked nothing on, are left out.
    """
    idx = np.asarray(level_index)
    steps, ratios = [], []
    for points, ok in runs:
        for t in range(1, min(len(points), len(idx))):
            ref = constant_points.get(int(idx[t]))
            if ref is None or t >= len(ref) or not ok[t] or ref[t] <= 0:
                continue
            steps.append(abs(int(idx[t]) - int(idx[t - 1])))
            ratios.append(points[t] / ref[t])
    s, r = np.array(steps, dtype=int), np.array(ratios)
    out = {}
    for lo, hi, name in STEP_BINS:
        mask = (s >= lo) & (s <= hi)
        if mask.any():
            out[name] = (float(np.median(r[mask])), int(mask.sum()))
    return out


def read_points(states_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """(tracked points, OK mask) per frame of one run's ``states.csv``."""
    with open(states_csv, newline="") as handle:
        rows = list(csv.DictReader(handle))
    points = np.array([float(r.get("tracked_points") or 0.0) for r in rows])
    return points, np.array([r["state"] == OK_STATE for r in rows])


def _constant_points(slam_dir: Path, levels: np.ndarray) -> dict[int, np.ndarray]:
    out = {}
    for i, level in enumerate(levels):
        runs = [read_points(p)[0] for p in sorted((slam_dir / f"const{round(100 * float(level)):03d}")
                                                  .glob("run*/states.csv"))]
        if runs:
            n = min(len(r) for r in runs)
            out[i] = np.median(np.stack([r[:n] for r in runs]), axis=0)
    return out


def report_sequence(results: Path, seq: str) -> list[str]:
    eval_dir = results / "eval" / seq
    conditions = {p.stem: read_condition(p) for p in sorted(eval_dir.glob("*.json"))}
    groups = fully_tracked_levels(conditions)
    lines = []
    if len(groups) < 3:
        return [f"{seq}: fewer than 3 constant levels tracked every frame in every run"]
    effect = level_effect(groups)
    pool = [w for v in groups.values() for w in v]
    lines.append(f"{seq}: levels {effect.levels[0]}-{effect.levels[-1]} % tracked every frame "
                 f"({len(effect.levels)} levels); mean WRMSE {effect.mean:.3f}, between-level sd "
                 f"{effect.between_sd:.3f}, within-level sd {effect.within_sd:.3f}, F "
                 f"{effect.f_ratio:.1f}, trend {effect.trend_per_100:+.3f} m per 100 %; pool of "
                 f"{len(pool)} runs, median {np.median(pool):.3f}")
    for name in COMPARED:
        if name in conditions:
            runs = run_wrmse(conditions[name])
            lines.append(f"  {name}: median {np.median(runs):.3f}, lower than a pool run in "
                         f"{100 * share_better(runs, pool):.0f} % of pairs")
    constant_points: dict[int, np.ndarray] | None = None  # read once, for both schedules
    for name in ("oracle", "ilc"):
        path = results / "schedules" / seq / f"{name}.parquet"
        if not path.is_file():
            continue
        schedule = read_schedule(path)
        text = f"  {name}: changes level on {100 * switch_share(schedule.level_index):.0f} % of frames"
        runs_dir = results / "slam" / seq / name
        tracked = [read_points(p) for p in sorted(runs_dir.glob("run*/states.csv"))]
        if tracked:
            if constant_points is None:
                constant_points = _constant_points(results / "slam" / seq, schedule.levels)
            bins = point_ratio_by_step(schedule.level_index, tracked, constant_points)
            text += "; tracked points / constant run at the same level, by step: " + ", ".join(
                f"{k} {v[0]:.2f} (n {v[1]})" for k, v in bins.items())
        lines.append(text)
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--sequence", action="append", default=None)
    args = parser.parse_args(argv)
    eval_root = args.results / "eval"
    sequences = args.sequence or sorted(
        p.name for p in eval_root.iterdir()
        if p.is_dir() and (p / "const100.json").is_file())
    for seq in sequences:
        print("\n".join(report_sequence(args.results, seq)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
