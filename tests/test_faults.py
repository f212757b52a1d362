# SPDX-License-Identifier: GPL-3.0-or-later
"""Fault injection, small and fast (issue 13): kill -9 mid-DAG then rerun, a SLAM engine that
crashes or hangs, a slam-run killed while its engine hangs, an unwritable output. Each asserts
that nothing is lost (the rerun completes, outputs are whole) and nothing stray is left
(no process, no ``.tmp-`` file or directory).

The cases that live elsewhere: parent SIGTERM/SIGKILL with a hanging engine and the
supervisor's own timeout in ``test_slam_process.py``; unwritable outputs, a blocked
``--gt-tum`` and ``--out`` equal to ``--bag`` in ``test_hardening.py``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from test_slam_runner import TINY, write_condition

from lightning_pipe.cli import main
from lightning_pipe.frames import FrameTable

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def _stray(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if ".tmp-" in p.name or p.name.endswith(".part")]


def _snakemake(workdir: Path, *args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"),
           "PATH": f"{Path(PY).parent}{os.pathsep}{os.environ['PATH']}"}
    return subprocess.Popen([PY, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d",
                             str(workdir), "--configfile", str(workdir / "test.yaml"),
                             "--cores", "1", *args], cwd=workdir, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, **kw)


def test_kill_9_mid_dag_then_rerun(tmp_path):
    """SIGKILL Snakemake and its running job mid-way; the rerun completes, outputs whole."""
    cfg = yaml.safe_load((ROOT / "config/test.yaml").read_text())
    cfg["sequences"]["tiny_train"]["frames"] = 12   # keep it fast: only ingest is exercised
    (tmp_path / "test.yaml").write_text(yaml.safe_dump(cfg))
    targets = ["results/frames/tiny_train/capture.parquet",
               "results/frames/tiny_eval/capture.parquet"]
    proc = _snakemake(tmp_path, *targets)
    deadline = time.monotonic() + 120
    # wait until the first job has started writing (a log or a temporary output exists)
    while time.monotonic() < deadline and proc.poll() is None:
        if (tmp_path / "logs").exists() and list((tmp_path / "logs").rglob("*.log")):
            break
        time.sleep(0.05)
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)   # Snakemake and every job it started
    proc.wait(timeout=30)
    proc.stdout.close()
    # the rerun (after the lock a killed Snakemake leaves is cleared) completes
    unlock = _snakemake(tmp_path, "--unlock")
    assert unlock.wait(timeout=120) == 0
    unlock.stdout.close()
    rerun = _snakemake(tmp_path, "--rerun-incomplete", *targets)
    out, _ = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, out[-3000:]
    for target in targets:
        table = FrameTable(tmp_path / target)
        assert len(table) >= 2
    assert not _stray(tmp_path / "results") and not _stray(tmp_path / "data")


ENGINE = textwrap.dedent("""
    import os, signal, sys, time
    mode = sys.argv[-1]
    if mode == "crash":
        os.kill(os.getpid(), signal.SIGSEGV)
    if mode == "hang":
        time.sleep(600)
""")


@pytest.mark.parametrize("mode,reason", [("crash", "SIGSEGV"), ("hang", "timed out")])
def test_slam_engine_crash_and_hang_are_failed_runs(tmp_path, mode, reason):
    """A crashing or hanging engine is a failed run (exit 0): status written, nothing stray."""
    engine = tmp_path / "engine.py"
    engine.write_text(ENGINE)
    dec, sched, _ = write_condition(tmp_path, 6, TINY)
    params = {"backend": "external", "timeout_s": 1.0, "external": {
        "command": f"{PY} {engine} {{images}} {mode}", "trajectory": "{out}/t.txt"}}
    out = tmp_path / "slam" / "run0"
    assert main(["slam-run", "--decomposition", str(dec), "--schedule", str(sched),
                 "--out", str(out), "--params", json.dumps(params)]) == 0
    status = json.loads((out / "status.json").read_text())
    assert status["ok"] is False and reason in status["reason"]
    assert not _stray(tmp_path / "slam")


def test_killed_slam_run_is_cleaned_by_the_next_run(tmp_path):
    """kill -9 of slam-run while its engine hangs: the engine dies, and the next run of the
    same target removes the temporary directory and completes."""
    engine = tmp_path / "engine.py"
    engine.write_text(ENGINE)
    dec, sched, _ = write_condition(tmp_path, 6, TINY)
    out = tmp_path / "slam" / "run0"

    def argv(mode: str, timeout: float) -> list[str]:
        params = {"backend": "external", "timeout_s": timeout, "external": {
            "command": f"{PY} {engine} {{images}} {mode}", "trajectory": "{out}/t.txt"}}
        return [PY, "-m", "lightning_pipe.cli", "slam-run", "--decomposition", str(dec),
                "--schedule", str(sched), "--out", str(out), "--params", json.dumps(params)]

    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen(argv("hang", 300), env=env, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(out.parent.glob(".run0.tmp-*/backend.log")):
        time.sleep(0.05)
    time.sleep(0.5)
    engines = _engine_pids(engine)
    assert engines, "the fake engine never started"
    proc.kill()
    proc.wait(timeout=30)
    end = time.monotonic() + 15
    while time.monotonic() < end and _engine_pids(engine):
        time.sleep(0.05)
    assert not _engine_pids(engine), "the engine outlived slam-run"
    assert list(out.parent.glob(".run0.tmp-*"))       # SIGKILL runs no cleanup ...
    done = subprocess.run(argv("crash", 5), env=env, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (out / "status.json").exists()
    assert not _stray(out.parent)                     # ... the next run does


def _engine_pids(engine: Path) -> list[int]:
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
            state = (proc / "stat").read_text().split(")")[-1].split()[0]
        except OSError:
            continue
        if str(engine).encode() in cmd and cmd[0] != b"" and state != "Z" \
                and b"slam-run" not in cmd and b"lightning_pipe.slam.process" not in cmd:
            pids.append(int(proc.name))
    return pids


@pytest.mark.parametrize("where", ["tum", "frames"])
def test_disk_full_leaves_nothing(tmp_path, capsys, monkeypatch, where):
    """ENOSPC while writing either output: one line, exit 2, neither output published."""
    import errno

    from test_ingest_sequence import make_bag

    import lightning_pipe.store as store_mod
    import lightning_pipe.trajectory as trajectory_mod

    bag = make_bag(tmp_path / "run.mcap", frames=3)

    def full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    if where == "tum":
        monkeypatch.setattr(trajectory_mod.np, "savetxt", full)
    else:
        monkeypatch.setattr(store_mod.TensorTableWriter, "append",
                            lambda self, **row: full("frames"))
    out, gt = tmp_path / "out" / "f.parquet", tmp_path / "out" / "gt.tum"
    code = main(["ingest-sequence", "--bag", str(bag), "--out", str(out), "--gt-tum", str(gt)])
    err = capsys.readouterr().err
    assert code == 2 and "No space left on device" in err and "Traceback" not in err
    assert not out.exists() and not gt.exists()
    assert not _stray(tmp_path)


def test_unwritable_log_is_one_line(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code = main(["ingest-sequence", "--bag", str(tmp_path / "none.mcap"), "--out",
                 str(tmp_path / "f.parquet"), "--log", str(blocker / "x.log")])
    err = capsys.readouterr().err
    assert code == 2 and str(blocker) in err and "Traceback" not in err
