# SPDX-License-Identifier: GPL-3.0-or-later
"""SLAM workers die with their parent and leave no temporary behind (issue 13, "SLAM orphans").

A fake engine hangs (and starts a grandchild that hangs too); its parent, a stand-in for
``slam-run`` (``run_with_timeout`` inside ``atomic_path``), is killed with SIGTERM or SIGKILL.
Afterwards no process of the run may be alive, and no ``.runN.tmp-PID`` directory may remain
(after SIGKILL: once the next run of the same target has started).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from lightning_pipe.slam.process import clean_stale_temporaries, run_with_timeout

SRC = str(Path(__file__).resolve().parents[1] / "src")

HANGING_ENGINE = textwrap.dedent("""
    import os, subprocess, sys, time
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    with open(sys.argv[1], "w") as fh:
        fh.write(f"{os.getpid()} {child.pid}\\n")
    time.sleep(600)
""")

PARENT = textwrap.dedent("""
    import sys
    from lightning_pipe.atomic import atomic_path
    from lightning_pipe.slam.process import run_with_timeout
    engine, pids, out, timeout = sys.argv[1:5]
    with atomic_path(out) as tmp:
        tmp.mkdir()
        outcome = run_with_timeout([sys.executable, engine, pids], tmp / "log.txt",
                                   float(timeout))
        (tmp / "outcome.txt").write_text(repr(outcome))
""")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purpose (it awaits its reaper)
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _wait_for(predicate, timeout: float = 15.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def _start(tmp_path: Path, timeout_s: float = 300.0) -> tuple[subprocess.Popen, list[int], Path]:
    engine = tmp_path / "engine.py"
    engine.write_text(HANGING_ENGINE)
    pids_file = tmp_path / "pids.txt"
    out = tmp_path / "slam" / "run0"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(engine), str(pids_file),
                               str(out), str(timeout_s)],
                              env={**os.environ, "PYTHONPATH": SRC})
    assert _wait_for(lambda: pids_file.exists() and pids_file.read_text().endswith("\n"))
    pids = [int(p) for p in pids_file.read_text().split()]
    assert all(_alive(p) for p in pids)
    return parent, pids, out


def _temporaries(out: Path) -> list[Path]:
    return sorted(out.parent.glob(f".{out.name}.tmp-*"))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_killing_the_parent_ends_the_engine(tmp_path, sig):
    parent, pids, out = _start(tmp_path)
    assert _temporaries(out)
    parent.send_signal(sig)
    parent.wait(timeout=30)
    assert _wait_for(lambda: not any(_alive(p) for p in pids)), "engine outlived its parent"
    assert not out.exists()
    if sig == signal.SIGTERM:
        assert not _temporaries(out), "SIGTERM must remove the temporary run directory"
    else:
        # SIGKILL runs no cleanup: the next run of the target removes what is left
        assert _temporaries(out)
        removed = clean_stale_temporaries(out)
        assert removed and not _temporaries(out)


def test_supervisor_enforces_the_timeout_when_the_parent_cannot(tmp_path):
    """A stopped parent (SIGSTOP) cannot time the engine out: its supervisor does."""
    parent, pids, out = _start(tmp_path, timeout_s=1.0)
    parent.send_signal(signal.SIGSTOP)
    try:
        assert _wait_for(lambda: not any(_alive(p) for p in pids), timeout=20)
    finally:
        parent.send_signal(signal.SIGCONT)
    assert parent.wait(timeout=30) == 0
    assert "timed_out=True" in (out / "outcome.txt").read_text()
    assert not _temporaries(out)


def test_timeout_and_crash_are_outcomes(tmp_path):
    hang = run_with_timeout([sys.executable, "-c", "import time; time.sleep(60)"],
                            tmp_path / "a.log", timeout_s=0.5)
    assert hang.timed_out and not hang.ok
    crash = run_with_timeout([sys.executable, "-c", "import os, signal; os.kill(os.getpid(), "
                              "signal.SIGSEGV)"], tmp_path / "b.log", timeout_s=30)
    assert crash.returncode == -signal.SIGSEGV and "SIGSEGV" in crash.describe()
    fine = run_with_timeout([sys.executable, "-c", "print('hi')"], tmp_path / "c.log", 30)
    assert fine.ok and "hi" in (tmp_path / "c.log").read_text()
    failed = run_with_timeout([sys.executable, "-c", "raise SystemExit(3)"], tmp_path / "d.log", 30)
    assert failed.returncode == 3
    assert not list(tmp_path.glob(".*outcome*"))


def test_stale_temporaries_of_living_processes_are_kept(tmp_path):
    out = tmp_path / "run0"
    mine = tmp_path / f".run0.tmp-{os.getppid()}"   # a living process (our parent)
    mine.mkdir()
    dead = tmp_path / ".run0.tmp-999999999"
    dead.mkdir()
    other = tmp_path / ".run1.tmp-999999999"
    other.mkdir()
    assert clean_stale_temporaries(out) == [dead]
    assert mine.exists() and other.exists()
