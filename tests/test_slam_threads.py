"""Every job that runs ORB-SLAM3 claims ``slam.threads`` cores (capped at ``--cores``), so at
``--cores 2`` or 3 nothing runs beside it: a paced run beside a heavy job lost tracking it kept
alone (docs/performance.md).

The jobs are found by what their shell line runs, not by rule name, so a new rule that runs
SLAM and forgets the claim fails here.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SLAM_COMMANDS = ("slam-run", "tune-worker", "tune-best")
JOB = re.compile(r"^(?:local)?rule (\w+):")


def _dry_run_jobs(workdir: Path, config: Path, cores: str) -> list[tuple[str, int, str]]:
    """(rule, threads, shell line) of each job a dry run of ``results/tables`` plans."""
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "-p", "--cores", cores, "-s",
         str(ROOT / "Snakefile"), "-d", str(workdir), "--configfile", str(config),
         "--", "results/tables"],
        capture_output=True, text=True, timeout=300, env=env, cwd=workdir)
    assert result.returncode == 0, result.stderr[-2000:]
    jobs: list[tuple[str, int, str]] = []
    rule, threads = None, 1
    for line in result.stdout.splitlines():
        stripped = line.strip()
        if m := JOB.match(stripped):
            rule, threads = m.group(1), 1
        elif rule and stripped.startswith("threads:"):
            threads = int(stripped.split(":", 1)[1])
        elif rule and stripped.startswith("Shell command:"):
            jobs.append((rule, threads, stripped.removeprefix("Shell command:").strip()))
            rule = None
    return jobs


def _runs_slam(shell: str) -> bool:
    return any(shell.startswith(f"lightning-pipe {command} ") for command in SLAM_COMMANDS)


@pytest.fixture(scope="module")
def tiny_config() -> Path:
    return ROOT / "config" / "test.yaml"


@pytest.mark.parametrize(("cores", "claim"), [("2", 2), ("4", 3)])
def test_every_slam_job_claims_the_configured_cores(tmp_path, tiny_config, cores, claim):
    """The default claim (3: a run's ~2.3 busy cores, rounded up) is capped at ``--cores``:
    at 2 a SLAM job takes both cores, at 4 it leaves one core, never a second SLAM run."""
    jobs = _dry_run_jobs(tmp_path, tiny_config, cores)
    slam = [(rule, threads) for rule, threads, shell in jobs if _runs_slam(shell)]
    ran = {shell.split()[1] for _, _, shell in jobs if _runs_slam(shell)}
    assert ran == set(SLAM_COMMANDS), f"the tiny DAG should run every SLAM command, ran {ran}"
    assert {"slam_relit", "slam_real", "slam_online"} <= {rule for rule, _ in slam}
    unclaimed = [(rule, threads) for rule, threads in slam if threads != claim]
    assert not unclaimed, f"SLAM jobs that leave a core to another job: {unclaimed}"


def test_a_smaller_claim_in_config_reaches_the_slam_jobs(tmp_path, tiny_config):
    cfg = yaml.safe_load(tiny_config.read_text())
    cfg["slam"]["threads"] = 1
    config = tmp_path / "one_thread.yaml"
    config.write_text(yaml.safe_dump(cfg))
    workdir = tmp_path / "work"
    workdir.mkdir()
    threads = {threads for _, threads, shell in _dry_run_jobs(workdir, config, "2")
               if _runs_slam(shell)}
    assert threads == {1}
