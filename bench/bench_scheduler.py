# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: the CPU the Snakemake process itself spends, per scheduler setting.

The default main job has hundreds of short jobs (SLAM runs of about 7 s) on 2 cores, so
whatever the Snakemake process spends comes out of the jobs' share. Two settings matter:

- ``--scheduler``: the ILP job selector (default) or greedy;
- ``--max-jobs-per-timespan`` (default ``100/1s``): after every pass of its main loop,
  Snakemake 9 starts a timer that wakes the loop again one timespan later, and every
  finished job wakes it once more. Each wake-up starts another timer, so the wake-ups per
  second grow with the jobs finished so far, and each pass re-evaluates the params and
  resources of every ready job and runs the job selector over them.

This runs one synthetic workflow (``--jobs`` independent jobs of ``--job-s`` seconds each,
plus a few long jobs holding cores while many short ones wait, as SLAM runs wait behind a
CLID training) under each setting in a fresh directory, with ``--cores 2``, and prints the
Snakemake process's own CPU seconds (children excluded, from ``getrusage`` in the process),
the wall time, and each setting's CPU against the default's, side by side:

    .venv/bin/python bench/bench_scheduler.py [--jobs 300] [--job-s 0.5]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

DEFAULT = "default (ilp, 100/1s)"
SETTINGS = {
    DEFAULT: [],
    "greedy, 100/1s": ["--scheduler", "greedy"],
    "greedy, 1000/10s": ["--scheduler", "greedy", "--max-jobs-per-timespan", "1000/10s"],
    # A longer timespan: fewer wake-ups still, but up to a minute's wait at exit (measured:
    # the same own CPU as 1000/10s, 50 s more wall; docs/performance.md).
    "greedy, 1000/60s": ["--scheduler", "greedy", "--max-jobs-per-timespan", "1000/60s"],
}

# Runs Snakemake's command line in this process and reports the process's own CPU at exit.
RUNNER = textwrap.dedent("""
    import atexit, json, resource, sys, time
    t0 = time.monotonic()
    out = sys.argv[1]
    def report():
        own = resource.getrusage(resource.RUSAGE_SELF)
        with open(out, "w") as f:
            json.dump({"cpu_s": own.ru_utime + own.ru_stime,
                       "wall_s": time.monotonic() - t0}, f)
    atexit.register(report)
    from snakemake.cli import main
    sys.argv = ["snakemake", *sys.argv[2:]]
    main()
""")


def snakefile(jobs: int, job_s: float, long_jobs: int, long_s: float) -> str:
    """Independent short jobs and a few long ones that hold both cores first."""
    return textwrap.dedent(f"""
        rule all:
            input: expand("short/{{i}}", i=range({jobs})), expand("long/{{i}}", i=range({long_jobs}))

        rule long:
            output: "long/{{i}}"
            threads: 2
            priority: 10
            shell: "sleep {long_s} && touch {{output}}"

        rule short:
            output: "short/{{i}}"
            threads: 1
            benchmark: "benchmarks/short/{{i}}.tsv"
            shell: "sleep {job_s} && touch {{output}}"
    """)


def run(setting: list[str], jobs: int, job_s: float, long_jobs: int, long_s: float
        ) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="bench-scheduler-") as tmp:
        work = Path(tmp)
        (work / "Snakefile").write_text(snakefile(jobs, job_s, long_jobs, long_s))
        (work / "runner.py").write_text(RUNNER)
        report = work / "report.json"
        cmd = [sys.executable, str(work / "runner.py"), str(report), "--cores", "2", "--quiet",
               "--workflow-profile", "none", *setting]
        subprocess.run(cmd, cwd=work, check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        return json.loads(report.read_text())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=300, help="short jobs")
    parser.add_argument("--job-s", type=float, default=0.5, help="seconds per short job")
    parser.add_argument("--long-jobs", type=int, default=2, help="2-thread jobs run first")
    parser.add_argument("--long-s", type=float, default=20.0, help="seconds per long job")
    args = parser.parse_args(argv)
    rows = {name: run(setting, args.jobs, args.job_s, args.long_jobs, args.long_s)
            for name, setting in SETTINGS.items()}
    base = rows[DEFAULT]["cpu_s"]
    print(f"{args.jobs} jobs of {args.job_s} s, {args.long_jobs} of {args.long_s} s "
          "holding both cores first, --cores 2")
    print(f"{'setting':24s} {'own CPU s':>10s} {'CPU s/job':>10s} {'wall s':>8s} {'vs default':>10s}")
    for name, row in rows.items():
        print(f"{name:24s} {row['cpu_s']:10.1f} {row['cpu_s'] / (args.jobs + args.long_jobs):10.3f}"
              f" {row['wall_s']:8.1f} {row['cpu_s'] / base:10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
