# SPDX-License-Identifier: GPL-3.0-or-later
"""Do two finished main jobs agree on the SLAM conditions whose inputs they share? Read only.

Built to answer one question of the oracle issue: does a SLAM result depend on what runs
beside it? Two main jobs of the same data, one that let two SLAM runs share the 2 cores and
one that runs each alone (`slam.threads`), give every fixed-level condition bit-identical
inputs (the simulator's captures and CLID's relit frames are seeded and reproducible on one
machine). Whatever differs between their runs is ORB-SLAM3's own nondeterminism plus the
effect of the load.

A condition is compared only when its inputs hold the same data in both jobs: the same
SHA-256, or for a Parquet table the same columns and values (a relit table's metadata names
its CLID checkpoint's digest, and a checkpoint records its own training time, so two jobs'
identical relit frames differ in bytes). Conditions whose schedule came from the tuning,
such as the oracle's, normally differ. Per condition it prints each job's median WRMSE and its
min-max, the median tracked fraction, the runs that lost frames (tracked fraction < 0.97),
the runs that dropped frames (tracked fraction more than 0.03 below the best run of the
same condition in either job: frames a repeat of the same images kept, which is what load
costs), and the two-sided exact permutation p-value of the WRMSE difference (the Mann-Whitney test
Table II uses, both directions). Conditions with fewer than 5 runs a side are listed but not
tested: with 2 runs a side no split can reach p < 0.05.

Then, for the tuning, the trials the two primary studies share: a seeded TPE proposes the
same startup trials in every study, and the same weights on the same score caches give the
same schedules (checked by each training sequence's mean level). Per shared trial and
sequence it prints each study's runs (WRMSE, tracked fraction); the sum is the dropped-frame
runs and the runs' spread (max/min WRMSE of a trial's runs on one sequence), what decides
how much of the objective is luck.

    .venv/bin/python bench/slam_load_agreement.py --a /tmp/jobA --b /tmp/jobB \
        [--label-a shared --label-b alone]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import statistics
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from lightning_pipe.evaluation.aggregate import read_condition
from lightning_pipe.report.slam_tables import SIGNIFICANCE, permutation_p_value, run_wrmse

LOST_FRAMES = 0.97    # a run "lost frames" below this tracked fraction
DROPPED = 0.03        # a run "dropped frames" this far below the condition's best repeat
TESTED_RUNS = 5       # runs a side from which a condition's difference is tested
STUDY_FILE = Path("results/tuning/seed0/study.json")
REAL_FRAMES = {"real000": "ref000", "real100": "ref100", "recording": "capture",
               "captured_oracle": "replay_oracle", "captured_ilc": "replay_ilc"}


@dataclass(frozen=True)
class Condition:
    name: str                 # "darklab/const100", "online/dark_hall/fixed000"
    eval_file: Path           # relative to a job's directory
    inputs: tuple[Path, ...]  # the files whose bytes decide the condition's frames


def conditions(job: Path) -> Iterator[Condition]:
    """Every evaluated SLAM condition of a job, with the files its frames come from."""
    results = Path("results")
    for eval_file in sorted((job / results / "eval").glob("*/*.json")):
        seq, cond = eval_file.parent.name, eval_file.stem
        if seq in ("clid", "energy", "relighting", "tuning", "online"):
            continue
        if cond in REAL_FRAMES:
            inputs: tuple[Path, ...] = (results / "frames" / seq / f"{REAL_FRAMES[cond]}.parquet",)
        else:
            inputs = (results / "relit" / f"{seq}.parquet",
                      results / "schedules" / seq / f"{cond}.parquet")
        yield Condition(f"{seq}/{cond}", eval_file.relative_to(job), inputs)
    for eval_file in sorted((job / results / "eval" / "online").glob("*/*.json")):
        run, cond = eval_file.parent.name, eval_file.stem
        yield Condition(f"online/{run}/{cond}", eval_file.relative_to(job),
                        (results / "online" / run / f"{cond}.parquet",))


@cache
def digest(path: Path) -> str:
    """SHA-256 of a file, read in 8 MiB blocks (the relit tables are hundreds of MB)."""
    sha = hashlib.sha256()
    with path.open("rb") as handle:
        while block := handle.read(8 << 20):
            sha.update(block)
    return sha.hexdigest()


@cache
def same_content(a: Path, b: Path) -> bool:
    """The same bytes, or a Parquet table with the same data (its metadata aside)."""
    if not (a.is_file() and b.is_file()):
        return False
    if digest(a) == digest(b):
        return True
    return a.suffix == ".parquet" and pq.read_table(a).equals(pq.read_table(b))


def same_inputs(cond: Condition, job_a: Path, job_b: Path) -> bool:
    return all(same_content(job_a / rel, job_b / rel) for rel in cond.inputs)


def study_trials(job: Path) -> dict[tuple[tuple[str, float], ...], dict[str, Any]]:
    """The primary study's completed trials with stored runs, keyed by their weights."""
    import optuna

    from lightning_pipe.tuning.storage import open_storage

    info = json.loads((job / STUDY_FILE).read_text())
    spec = str(info["storage"])
    if "://" not in spec:           # a file path, relative to the job's directory
        spec = str(job / spec)
    study = optuna.load_study(study_name=info["study"], storage=open_storage(spec))
    return {tuple(sorted(t.params.items())): t.user_attrs["sequences"] for t in study.trials
            if t.state == optuna.trial.TrialState.COMPLETE and t.user_attrs.get("sequences")
            and all("run_metrics" in v for v in t.user_attrs["sequences"].values())}


def compare_studies(job_a: Path, job_b: Path, la: str, lb: str) -> None:
    if not ((job_a / STUDY_FILE).is_file() and (job_b / STUDY_FILE).is_file()):
        print(f"\nno {STUDY_FILE} in both jobs: no tuning comparison")
        return
    trials_a, trials_b = study_trials(job_a), study_trials(job_b)
    print(f"\n| shared tuning trial | sequence | level | runs {la} (WRMSE/tracked) "
          f"| runs {lb} (WRMSE/tracked) |")
    print("|---|---|---|---|---|")
    dropped = {la: 0, lb: 0}
    ratios: dict[str, list[float]] = {la: [], lb: []}
    shared = 0
    for weights, seqs_a in trials_a.items():
        seqs_b = trials_b.get(weights)
        if seqs_b is None or set(seqs_a) != set(seqs_b) or any(
                abs(seqs_a[n]["mean_level"] - seqs_b[n]["mean_level"]) > 1e-9 for n in seqs_a):
            continue
        shared += 1
        label = ", ".join(f"{k} {v:.3g}" for k, v in weights)
        for name in sorted(seqs_a):
            runs = {la: seqs_a[name]["run_metrics"], lb: seqs_b[name]["run_metrics"]}
            best = max(float(r["tracked_fraction"]) for rs in runs.values() for r in rs)
            cells = []
            for lab, rs in runs.items():
                tracked = [float(r["tracked_fraction"]) for r in rs]
                wrmse = [math.inf if r["WRMSE"] is None else float(r["WRMSE"]) for r in rs]
                dropped[lab] += sum(t < best - DROPPED for t in tracked)
                if all(math.isfinite(w) and w > 0 for w in wrmse):
                    ratios[lab].append(max(wrmse) / min(wrmse))
                cells.append(" ".join(f"{w:.3f}/{t:.2f}" for w, t in zip(wrmse, tracked,
                                                                        strict=True)))
            print(f"| {label} | {name} | {seqs_a[name]['mean_level']:.2f} | {cells[0]} "
                  f"| {cells[1]} |")
    print(f"\nshared tuning trials: {shared}; dropped-frame runs {la} {dropped[la]}, "
          f"{lb} {dropped[lb]}; median max/min WRMSE of a trial's runs on a sequence: "
          + ", ".join(f"{lab} {statistics.median(r):.2f}" if r else f"{lab} -"
                      for lab, r in ratios.items()))


def two_sided_p(a: list[float], b: list[float]) -> float:
    return min(1.0, 2 * min(permutation_p_value(a, b), permutation_p_value(b, a)))


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.3f} [{min(values):.3f}-{max(values):.3f}]"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", type=Path, required=True, help="the first job's directory")
    parser.add_argument("--b", type=Path, required=True, help="the second job's directory")
    parser.add_argument("--label-a", default="A")
    parser.add_argument("--label-b", default="B")
    args = parser.parse_args(argv)
    la, lb = args.label_a, args.label_b
    print(f"| condition | runs | WRMSE {la} | WRMSE {lb} | tracked {la} | tracked {lb} "
          f"| lost-frame runs {la} / {lb} | dropped-frame runs {la} / {lb} | p (two-sided) |")
    print("|---|---|---|---|---|---|---|---|---|")
    tested = differing = skipped = 0
    lost = {la: 0, lb: 0}
    dropped = {la: 0, lb: 0}
    runs_total = {la: 0, lb: 0}
    for cond in conditions(args.a):
        other = args.b / cond.eval_file
        if not other.is_file() or not same_inputs(cond, args.a, args.b):
            skipped += 1
            continue
        ca, cb = read_condition(args.a / cond.eval_file), read_condition(other)
        wa, wb = run_wrmse(ca), run_wrmse(cb)
        ta = [float(r.get("tracked_fraction", 0.0)) for r in ca["runs"]]
        tb = [float(r.get("tracked_fraction", 0.0)) for r in cb["runs"]]
        lost_a, lost_b = sum(t < LOST_FRAMES for t in ta), sum(t < LOST_FRAMES for t in tb)
        best = max(ta + tb)
        drop_a = sum(t < best - DROPPED for t in ta)
        drop_b = sum(t < best - DROPPED for t in tb)
        dropped[la] += drop_a
        dropped[lb] += drop_b
        lost[la] += lost_a
        lost[lb] += lost_b
        runs_total[la] += len(ta)
        runs_total[lb] += len(tb)
        if min(len(wa), len(wb)) >= TESTED_RUNS:
            p = two_sided_p(wa, wb)
            tested += 1
            differing += p < SIGNIFICANCE
            p_text = f"{p:.3f}" + (" *" if p < SIGNIFICANCE else "")
        else:
            p_text = "not tested"
        print(f"| {cond.name} | {len(wa)} / {len(wb)} | {spread(wa)} | {spread(wb)} "
              f"| {statistics.median(ta):.3f} | {statistics.median(tb):.3f} "
              f"| {lost_a} / {lost_b} | {drop_a} / {drop_b} | {p_text} |")
    print()
    print(f"conditions with identical inputs tested (>= {TESTED_RUNS} runs a side): {tested}; "
          f"WRMSE differs at p < {SIGNIFICANCE}: {differing}; "
          f"skipped (inputs differ or missing): {skipped}")
    print(f"runs that lost frames (tracked < {LOST_FRAMES}): {la} {lost[la]} of "
          f"{runs_total[la]}, {lb} {lost[lb]} of {runs_total[lb]}")
    print(f"runs that dropped frames (tracked > {DROPPED} below the condition's best run): "
          f"{la} {dropped[la]}, {lb} {dropped[lb]}")
    compare_studies(args.a, args.b, la, lb)
    return 0


if __name__ == "__main__":
    sys.exit(main())
