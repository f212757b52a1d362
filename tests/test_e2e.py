"""The whole DAG on the tiny config: simulate -> ingest -> CLID -> scores -> oracle -> tuning
-> SLAM -> ILC -> tables and figures, then the rerun and add-a-sequence behaviour."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SNAKEMAKE = [sys.executable, "-m", "snakemake"]
pytestmark = pytest.mark.slow


def _snakemake(workdir: Path, config: Path, *args: str, timeout: int = 900
               ) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    return subprocess.run(
        [*SNAKEMAKE, "-s", str(ROOT / "Snakefile"), "-d", str(workdir), "--configfile",
         str(config), *args],
        capture_output=True, text=True, timeout=timeout, env=env, cwd=workdir,
    )


def _planned_jobs(result: subprocess.CompletedProcess) -> list[tuple[str, str]]:
    """(rule, wildcards) of each job a dry run plans."""
    jobs, rule = [], None
    for line in result.stdout.splitlines():
        m = re.match(r"^(?:local)?rule (\w+):", line.strip())
        if m:
            rule = m.group(1)
            jobs.append((rule, ""))
        elif rule and line.strip().startswith("wildcards:"):
            jobs[-1] = (rule, line.strip())
    return jobs


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("pipeline")
    config = workdir / "test.yaml"
    shutil.copy(ROOT / "config/test.yaml", config)
    run = _snakemake(workdir, config, "--cores", "2")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return workdir, config


def test_every_table_and_figure_is_built(pipeline):
    workdir, _ = pipeline
    tables = workdir / "results/tables"
    for stem in ("oracle", "oracle_captured", "oracle_sweep", "best_fixed_level", "online",
                 "relighting", "relighting_sequences"):
        for ext in (".csv", ".md", ".tex"):
            assert (tables / f"{stem}{ext}").is_file(), f"{stem}{ext} missing"
    oracle = pd.read_csv(tables / "oracle.csv")
    assert list(oracle["Sequence"]) == ["tiny_train", "tiny_eval"]
    assert {"0% C", "OIS WRMSE", "100% WRMSE", "ILC C", "OIS power P (W)"} <= set(oracle.columns)
    sweep = pd.read_csv(tables / "oracle_sweep.csv")
    assert {"const000", "const050", "const100", "feedback", "oracle", "ilc", "real000",
            "real100", "recording", "captured_oracle"} <= set(sweep["Schedule"])
    online = pd.read_csv(tables / "online.csv")
    assert list(online["Run"]) == ["tiny_online"]
    relighting = pd.read_csv(tables / "relighting.csv")
    assert {"CLID", "naive (level ratio)"} <= set(relighting["method"])
    for fig in ("relighting.png", "oracle_tiny_train.png", "oracle_tiny_eval.png",
                "ilc_tiny_online.png"):
        assert (workdir / "results/figures" / fig).stat().st_size > 1000
    # Every job wrote its log; the raw recordings are real MCAP bags.
    assert (workdir / "logs/ingest/tiny_train/capture.log").is_file()
    assert (workdir / "data/sequences/tiny_train.mcap").read_bytes()[:5] == b"\x89MCAP"


def test_slam_tracks_on_the_tiny_config(pipeline):
    """At least one tiny schedule tracked: C > 0 with a finite WRMSE (guards the SLAM path).

    Measured for the settings in config/test.yaml (2026-12-16): stereo ORB-SLAM3 at 160x120,
    48 frames, orb n_levels 4 / 2000 features / FAST 4-2 and a 512-word vocabulary tracked
    all 48 frames of ref100 and 38 of the capture; with a 16-word vocabulary it lost the
    reference keyframe every other frame (C 0 everywhere). Monocular at 96x72 never
    initialised.
    """
    import json
    import math

    workdir, _ = pipeline
    tracked = []
    for path in sorted((workdir / "results/eval").rglob("*.json")):
        data = json.loads(path.read_text())
        for run in data.get("runs", []) if isinstance(data, dict) else []:
            c, w = run.get("C"), run.get("WRMSE")
            if c and c > 0 and w is not None and math.isfinite(w):
                tracked.append((path.relative_to(workdir), c, w))
    assert tracked, "no tiny schedule tracked: every SLAM-derived number is C 0 / WRMSE inf"


def test_second_run_has_nothing_to_do(pipeline):
    workdir, config = pipeline
    dry = _snakemake(workdir, config, "-n", "--cores", "2")
    assert dry.returncode == 0, dry.stderr[-2000:]
    assert _planned_jobs(dry) == [], dry.stdout[-2000:]


def test_adding_a_sequence_plans_only_its_jobs(pipeline, tmp_path):
    workdir, config = pipeline
    cfg = yaml.safe_load(config.read_text())
    cfg["sequences"]["tiny_new"] = {"source": "sim", "scenario": "tunnel_in", "role": "eval",
                                    "frames": 24, "seed": 5}
    extended = tmp_path / "extended.yaml"
    extended.write_text(yaml.safe_dump(cfg))
    dry = _snakemake(workdir, extended, "-n", "--cores", "2")
    assert dry.returncode == 0, dry.stderr[-2000:]
    jobs = _planned_jobs(dry)
    assert jobs, "adding a sequence must plan work"
    shared = {"tables", "relight_eval", "all", "energy_terms", "tune_report"}  # summaries
    for rule, wildcards in jobs:
        if rule in shared:
            continue
        assert "tiny_new" in wildcards, f"{rule} {wildcards} reruns for an added eval sequence"
    assert any(rule == "simulate_sequence" for rule, _ in jobs)
    assert not any(rule in ("clid_pretrain", "clid_finetune", "policy_train", "tune_worker")
                   for rule, _ in jobs)


def test_bad_config_stops_naming_the_key(tmp_path):
    cfg = yaml.safe_load((ROOT / "config/test.yaml").read_text())
    cfg["sequences"]["tiny_train"]["capture_level"] = 1.5
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(cfg))
    dry = _snakemake(tmp_path, bad, "-n")
    assert dry.returncode != 0
    assert "capture_level" in dry.stdout + dry.stderr
    assert not (tmp_path / "results").exists()
