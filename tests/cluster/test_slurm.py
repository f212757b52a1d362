"""The cluster path on a real single-node SLURM cluster (tests/cluster/run_slurm.sh).

Skipped unless ``sbatch`` is on PATH and LIGHTNING_SLURM_TEST=1: it needs root, installs
Debian packages when missing and starts daemons, so it never runs by accident.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_slurm_extra_agrees_with_its_lock():
    """pyproject's optional extra `slurm` and envs/requirements-slurm.lock pin the same."""
    extra = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]["slurm"]
    lock = [line.strip() for line in (ROOT / "envs/requirements-slurm.lock").read_text()
            .splitlines() if line.strip() and not line.startswith("#")]
    assert sorted(extra) == sorted(lock)
    assert all(re.fullmatch(r"[a-z0-9-]+==[0-9.]+", p) for p in lock)


@pytest.mark.cluster
@pytest.mark.slow
@pytest.mark.skipif(shutil.which("sbatch") is None or os.environ.get("LIGHTNING_SLURM_TEST") != "1",
                    reason="needs sbatch on PATH and LIGHTNING_SLURM_TEST=1")
def test_tiny_config_through_slurm(tmp_path):
    env = {**os.environ, "LP_SLURM_DIR": str(tmp_path / "slurm")}
    run = subprocess.run(["bash", str(ROOT / "tests/cluster/run_slurm.sh")], env=env,
                         capture_output=True, text=True, timeout=3600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    summary = json.loads((tmp_path / "slurm/summary.json").read_text())
    assert summary["cluster_jobs"] > 0
    assert "COMPLETED" in (tmp_path / "slurm/sacct.txt").read_text()
