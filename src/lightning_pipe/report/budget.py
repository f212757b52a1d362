"""The time budget of a pipeline run, summed from Snakemake's benchmark files.

Every heavy rule names a ``benchmark:`` file under ``benchmarks/<stage>/…``; Snakemake writes
one TSV row per run of the job (more with ``repeat()``) with the columns ``s, h:m:s, max_rss,
max_vms, max_uss, max_pss, io_in, io_out, mean_load, cpu_time`` (plus ``jobid, rule_name, …``
in its extended format). The budget groups the files by the first ``depth`` folders of their
path below the benchmark root (the stage) and sums wall and CPU seconds, so the README can
quote a command instead of hand-typed numbers that go stale.

Why these aggregates: wall seconds summed over jobs is the job time a stage costs (on
2 cores the run's wall clock is roughly that over 2); CPU seconds show which stages use
their threads; the peak RSS is the largest single job of the stage (jobs of one stage may
run side by side, so the run's peak can be higher). ``NA`` values (a job too short for the
sampler) count as missing, not zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from lightning_pipe.errors import InputError

#: columns the budget needs from each benchmark file
REQUIRED = ("s", "max_rss", "cpu_time")
TOTAL = "TOTAL"


@dataclass(frozen=True)
class BenchmarkRun:
    """One row of one benchmark file."""

    stage: str
    job: str  # the file, relative to the benchmark root
    wall_s: float
    cpu_s: float  # NaN when Snakemake wrote NA
    max_rss_mb: float  # NaN when Snakemake wrote NA


def _number(value: str, path: Path, column: str) -> float:
    text = value.strip()
    if text in ("NA", "-", ""):
        return math.nan
    try:
        number = float(text)
    except ValueError:
        raise InputError(path, f"column '{column}' holds {text!r}, not a number") from None
    if not math.isfinite(number) or number < 0:
        raise InputError(path, f"column '{column}' holds {text!r}, not a non-negative number")
    return number


def read_benchmark(path: str | Path, root: str | Path, depth: int = 1) -> list[BenchmarkRun]:
    """The rows of one Snakemake benchmark TSV; an unusable file raises InputError naming it."""
    path, root = Path(path), Path(root)
    try:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not readable ({exc})") from None
    if not lines:
        raise InputError(path, "empty benchmark file (no header)")
    header = lines[0].split("\t")
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError(path, f"not a Snakemake benchmark file: no column(s) {', '.join(missing)}")
    if len(lines) < 2:
        raise InputError(path, "benchmark file has a header but no rows")
    rel = path.relative_to(root)
    folders = rel.parent.parts
    stage = "/".join(folders[:depth]) if folders else "(top)"
    runs = []
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split("\t")
        if len(cells) != len(header):
            raise InputError(path, f"line {number} has {len(cells)} fields, the header "
                                   f"{len(header)}")
        row = dict(zip(header, cells, strict=True))
        wall = _number(row["s"], path, "s")
        if math.isnan(wall):
            raise InputError(path, f"line {number}: wall seconds 's' is missing")
        runs.append(BenchmarkRun(stage, rel.as_posix(), wall,
                                 _number(row["cpu_time"], path, "cpu_time"),
                                 _number(row["max_rss"], path, "max_rss")))
    return runs


def collect(root: str | Path, depth: int = 1) -> list[BenchmarkRun]:
    """Every run of every ``*.tsv`` below ``root`` (sorted paths, so the order is stable)."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(root, "benchmark folder does not exist")
    if depth < 1:
        raise ValueError(f"depth must be >= 1, got {depth}")
    files = sorted(p for p in root.rglob("*.tsv") if p.is_file() and not p.name.startswith("."))
    if not files:
        raise InputError(root, "no benchmark files (*.tsv) below this folder")
    return [run for f in files for run in read_benchmark(f, root, depth)]


def _nansum(values: pd.Series) -> float:
    return float(values.sum()) if values.notna().any() else math.nan


def _nanmax(values: pd.Series) -> float:
    return float(values.max()) if values.notna().any() else math.nan


def budget_table(runs: list[BenchmarkRun]) -> pd.DataFrame:
    """One row per stage (most wall time first) and a TOTAL row.

    Columns: stage, jobs (benchmark files), runs (rows; > jobs with ``repeat()``),
    wall_s, cpu_s, cpu_per_wall (over the runs with a CPU time), wall_share (of the total),
    mean_wall_s per run,
    peak_rss_MB (largest single job).
    """
    if not runs:
        raise ValueError("no benchmark runs to sum")
    df = pd.DataFrame([r.__dict__ for r in runs])
    rows = []
    for stage, group in df.groupby("stage", sort=False):
        timed = group["cpu_s"].notna()
        rows.append({"stage": stage, "jobs": group["job"].nunique(), "runs": len(group),
                     "wall_s": float(group["wall_s"].sum()), "cpu_s": _nansum(group["cpu_s"]),
                     "timed_wall_s": float(group.loc[timed, "wall_s"].sum()),
                     "peak_rss_MB": _nanmax(group["max_rss_mb"])})
    table = pd.DataFrame(rows).sort_values(["wall_s", "stage"], ascending=[False, True])
    total: dict[str, Any] = {"stage": TOTAL, "jobs": int(table["jobs"].sum()),
                             "runs": int(table["runs"].sum()),
                             "wall_s": float(table["wall_s"].sum()),
                             "cpu_s": _nansum(table["cpu_s"]),
                             "timed_wall_s": float(table["timed_wall_s"].sum()),
                             "peak_rss_MB": _nanmax(table["peak_rss_MB"])}
    table = pd.concat([table, pd.DataFrame([total])], ignore_index=True)
    # CPU per wall second over the runs that have a CPU time (an NA is missing, not zero)
    table["cpu_per_wall"] = table["cpu_s"] / table["timed_wall_s"].where(
        table["timed_wall_s"] > 0)
    total_wall = float(total["wall_s"])
    table["wall_share"] = table["wall_s"] / total_wall if total_wall > 0 else math.nan
    table["mean_wall_s"] = table["wall_s"] / table["runs"]
    return table[["stage", "jobs", "runs", "wall_s", "cpu_s", "cpu_per_wall", "wall_share",
                  "mean_wall_s", "peak_rss_MB"]]


def write_budget(root: str | Path, stem: str | Path, depth: int = 1) -> list[Path]:
    """Read ``root``, write ``stem``.csv/.md/.tex (each atomically); return the paths."""
    from lightning_pipe.tables import write_table

    table = budget_table(collect(root, depth))
    return write_table(table, stem, caption="Job time by stage (sum of Snakemake benchmark "
                                            "files; wall and CPU s, largest job's RSS)",
                       float_format="{:.2f}")
