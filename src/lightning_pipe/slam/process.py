"""Run a SLAM engine in a child process group with a wall-clock limit.

SLAM engines crash instead of raising (ORB-SLAM3 calls ``exit()`` on bad settings,
segfaults on some inputs, has aborted and hung at shutdown): each run gets its own process
group, so a hang or a crash — of the engine or anything it started — ends that run and is
reported as a failed run, never as a failed pipeline.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

KILL_GRACE_S = 5.0


@dataclass(frozen=True)
class ProcessOutcome:
    returncode: int | None     # None: killed after the timeout
    timed_out: bool
    wall_s: float

    @property
    def ok(self) -> bool:
        return not self.timed_out and self.returncode == 0

    def describe(self) -> str:
        """One line for status.json's ``reason``."""
        if self.timed_out:
            return f"timed out after {self.wall_s:.1f} s and was killed"
        if self.returncode is None or self.returncode == 0:
            return "finished"
        if self.returncode < 0:
            try:
                name = signal.Signals(-self.returncode).name
            except ValueError:
                name = f"signal {-self.returncode}"
            return f"crashed ({name})"
        return f"exited with status {self.returncode}"


def _kill_group(proc: subprocess.Popen) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=KILL_GRACE_S)
            return
        except subprocess.TimeoutExpired:
            continue


def run_with_timeout(argv: Sequence[str], log_path: str | Path, timeout_s: float,
                     cwd: str | Path | None = None, env: Mapping[str, str] | None = None
                     ) -> ProcessOutcome:
    """Run ``argv`` (stdout and stderr to ``log_path``), killing its group after ``timeout_s``."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    started = time.perf_counter()
    with open(log_path, "ab") as log:
        proc = subprocess.Popen(list(argv), stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, cwd=cwd, env=full_env,
                                start_new_session=True)
        try:
            returncode = proc.wait(timeout=timeout_s)
            timed_out = False
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            returncode, timed_out = None, True
        except BaseException:
            _kill_group(proc)
            raise
        finally:
            # Anything the engine left behind in its group goes with it.
            if proc.poll() is not None:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(proc.pid, signal.SIGKILL)
    return ProcessOutcome(returncode, timed_out, time.perf_counter() - started)


def log_tail(path: str | Path, lines: int = 8, max_chars: int = 1500) -> str:
    """The last lines of a log, for status.json (the full log stays beside it)."""
    try:
        data = Path(path).read_bytes()[-20000:].decode(errors="replace")
    except OSError:
        return ""
    text = "\n".join(line for line in data.splitlines() if line.strip())
    return "\n".join(text.splitlines()[-lines:])[-max_chars:]
