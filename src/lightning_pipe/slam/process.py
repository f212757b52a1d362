"""Run a SLAM engine in a child process group with a wall-clock limit, and never leave it behind.

SLAM engines crash instead of raising (ORB-SLAM3 calls ``exit()`` on bad settings,
segfaults on some inputs, has aborted and hung at shutdown): each run gets its own process
group, so a hang or a crash — of the engine or anything it started — ends that run and is
reported as a failed run, never as a failed pipeline.

The engine must also die when the command that started it dies. An OOM killer or a batch
scheduler ends ``slam-run`` with SIGTERM or SIGKILL, and a parent's ``finally`` never runs
after SIGKILL; an engine left running under PID 1 with a hung tracker would run forever.
So the engine does not run directly under the parent but under a small supervisor
(``python -m lightning_pipe.slam.process``), the leader of the run's process group, which

- gets SIGTERM when its parent dies (Linux ``PR_SET_PDEATHSIG``) and, as a watchdog, also
  checks every 0.1 s that its parent pid is still its parent (any POSIX system);
- enforces the run's timeout itself (the parent may be stopped, or dead);
- on any of these, or when the engine ends, kills the whole group (the engine and anything
  it started) and writes the outcome to a small status file the parent reads;
- starts the engine with ``PR_SET_PDEATHSIG = SIGKILL`` too, so even a SIGKILLed supervisor
  takes the engine with it.

Temporary run directories (``.runN.tmp-PID``) are removed on every exit path the process
sees (exception, SIGTERM, SIGINT); those of processes killed outright (SIGKILL) are removed
by the next run of the same target (``clean_stale_temporaries``).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

KILL_GRACE_S = 5.0
WATCH_PERIOD_S = 0.1
# The supervisor's timeout is a backstop behind the parent's: a little later, so that a
# living parent reports the timeout itself.
SUPERVISOR_MARGIN_S = 2.0
_PR_SET_PDEATHSIG = 1


class Terminated(BaseException):
    """SIGTERM, raised where the process was, so that ``finally`` blocks and cleanups run."""


@dataclass(frozen=True)
class ProcessOutcome:
    returncode: int | None     # None: killed after the timeout
    timed_out: bool
    wall_s: float
    stalled_s: float | None = None  # killed for making no progress for this long

    @property
    def ok(self) -> bool:
        return not self.timed_out and self.returncode == 0

    def describe(self) -> str:
        """One line for status.json's ``reason``."""
        if self.stalled_s is not None:
            return (f"stalled (no progress for {self.stalled_s:.0f} s) and was killed after "
                    f"{self.wall_s:.1f} s")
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


def set_parent_death_signal(sig: int) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux only)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return False


def _die_with(sig: int, parent: int) -> Callable[[], None]:
    """A preexec function: the child gets ``sig`` when ``parent`` dies (or has died)."""

    def preexec() -> None:
        set_parent_death_signal(sig)
        if os.getppid() != parent:  # the parent died before prctl took effect
            os.kill(os.getpid(), sig)

    return preexec


@contextlib.contextmanager
def terminate_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises ``Terminated`` (main thread only; else a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Terminated(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _kill_group(pgid: int, proc: subprocess.Popen | None = None) -> None:
    """SIGTERM the group, then SIGKILL it after a grace period (or at once when it is gone)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(pgid, sig)
        except (ProcessLookupError, PermissionError):
            return
        if proc is None:
            continue
        try:
            proc.wait(timeout=KILL_GRACE_S)
        except subprocess.TimeoutExpired:
            continue
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, signal.SIGKILL)


#: How often a watched process's progress is looked at (seconds).
PROGRESS_POLL_S = 1.0


def run_with_timeout(argv: Sequence[str], log_path: str | Path, timeout_s: float,
                     cwd: str | Path | None = None, env: Mapping[str, str] | None = None,
                     progress: Callable[[], object] | None = None,
                     stall_s: float | None = None) -> ProcessOutcome:
    """Run ``argv`` (stdout and stderr to ``log_path``), killing its group after ``timeout_s``.

    The engine runs under the supervisor (module docstring): it dies with this process,
    whatever kills it, and its timeout holds even when this process cannot enforce it.
    With ``progress`` (any value that changes while the process works, such as the size of
    the files it writes) and ``stall_s``, a process whose progress has not changed for
    ``stall_s`` is killed at once (``stalled_s``): a hang is found in a minute, not after
    a timeout sized for the slowest honest run.
    """
    full_env = dict(os.environ)
    full_env.update(env or {})
    # The supervisor imports this module: let it find the package this process runs.
    package_root = str(Path(__file__).resolve().parents[2])
    full_env["PYTHONPATH"] = os.pathsep.join(
        p for p in (package_root, full_env.get("PYTHONPATH", "")) if p)
    log_path = Path(log_path)
    status_path = log_path.with_name(f".{log_path.name}.outcome-{os.getpid()}.json")
    status_path.unlink(missing_ok=True)
    supervisor = [sys.executable, "-m", "lightning_pipe.slam.process", "--parent",
                  str(os.getpid()), "--timeout", repr(float(timeout_s) + SUPERVISOR_MARGIN_S),
                  "--status", str(status_path), "--", *argv]
    started = time.perf_counter()
    try:
        with open(log_path, "ab") as log, terminate_raises():
            proc = subprocess.Popen(supervisor, stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, cwd=cwd, env=full_env,
                                    start_new_session=True,
                                    preexec_fn=_die_with(signal.SIGTERM, os.getpid()))
            stalled: float | None = None
            try:
                returncode, timed_out, stalled = _wait_watching(
                    proc, started + timeout_s, progress if stall_s is not None else None,
                    stall_s or 0.0)
                if timed_out:
                    _kill_group(proc.pid, proc)
            except BaseException:
                _kill_group(proc.pid, proc)
                raise
            finally:
                # Anything the engine left behind in its group goes with it.
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(proc.pid, signal.SIGKILL)
        if status_path.exists():
            reported = json.loads(status_path.read_text())
            if reported.get("timed_out"):
                returncode, timed_out = None, True
            elif not timed_out:
                returncode = reported.get("returncode")
    finally:
        status_path.unlink(missing_ok=True)
    return ProcessOutcome(returncode, timed_out, time.perf_counter() - started, stalled)


def _wait_watching(proc: subprocess.Popen, deadline: float,
                   progress: Callable[[], object] | None, stall_s: float
                   ) -> tuple[int | None, bool, float | None]:
    """(returncode, timed out, stalled for) of ``proc``: it ends, passes ``deadline``
    (``time.perf_counter()``), or (with ``progress``) shows no progress for ``stall_s``."""
    last = progress() if progress is not None else None
    changed = time.perf_counter()
    while True:
        now = time.perf_counter()
        wait = max(deadline - now, 0.0)
        if progress is not None:
            wait = min(wait, PROGRESS_POLL_S)
        try:
            return proc.wait(timeout=wait), False, None
        except subprocess.TimeoutExpired:
            now = time.perf_counter()
            if now >= deadline:
                return None, True, None
            if progress is None:
                continue
            seen = progress()
            if seen != last:
                last, changed = seen, now
            elif now - changed >= stall_s:
                return None, True, now - changed


def _temporary_pid(name: str, target: str) -> int | None:
    match = re.fullmatch(rf"\.{re.escape(target)}\.tmp-(\d+)", name)
    return int(match.group(1)) if match else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale_temporaries(target: str | Path) -> list[Path]:
    """Remove ``.NAME.tmp-PID`` siblings of ``target`` whose process is gone; returns them.

    ``atomic_path`` removes its temporary on every exit a process sees; one killed outright
    (SIGKILL, OOM) leaves it, and the next run of the same target cleans it here.
    """
    target = Path(target)
    removed: list[Path] = []
    if not target.parent.is_dir():
        return removed
    for entry in target.parent.iterdir():
        pid = _temporary_pid(entry.name, target.name)
        if pid is None or pid == os.getpid() or _alive(pid):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


def log_tail(path: str | Path, lines: int = 8, max_chars: int = 1500) -> str:
    """The last lines of a log, for status.json (the full log stays beside it)."""
    try:
        data = Path(path).read_bytes()[-20000:].decode(errors="replace")
    except OSError:
        return ""
    text = "\n".join(line for line in data.splitlines() if line.strip())
    return "\n".join(text.splitlines()[-lines:])[-max_chars:]


# --- the supervisor ---------------------------------------------------------------------

def _supervise(parent: int, timeout_s: float, status: Path, argv: list[str]) -> int:
    """Run ``argv`` in this process group until it ends, times out or the parent dies."""
    stop = {"why": ""}

    def on_term(signum: int, frame: object) -> None:
        stop["why"] = "terminated"

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)
    set_parent_death_signal(signal.SIGTERM)
    if os.getppid() != parent:
        return 1
    started = time.monotonic()
    engine = subprocess.Popen(argv, stdin=subprocess.DEVNULL,
                              preexec_fn=_die_with(signal.SIGKILL, os.getpid()))
    outcome: dict[str, object] = {"returncode": None, "timed_out": False}
    while True:
        code = engine.poll()
        if code is not None:
            outcome["returncode"] = code
            break
        if os.getppid() != parent:
            stop["why"] = "parent died"
        elif time.monotonic() - started > timeout_s:
            stop["why"] = "timed out"
            outcome["timed_out"] = True
        if stop["why"]:
            print(f"lightning-pipe slam supervisor: {stop['why']}; killing the engine",
                  file=sys.stderr, flush=True)
            break
        time.sleep(WATCH_PERIOD_S)
    tmp = status.with_name(status.name + ".part")
    with contextlib.suppress(OSError):
        tmp.write_text(json.dumps(outcome))
        os.replace(tmp, status)
    # End the group: the engine and anything it started; this process ignores the SIGTERM.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(0, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        engine.wait(timeout=KILL_GRACE_S if stop["why"] != "parent died" else 0.5)
    sys.stdout.flush()
    sys.stderr.flush()
    os.killpg(0, signal.SIGKILL)  # stragglers, and this process last
    return 1  # pragma: no cover - not reached


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m lightning_pipe.slam.process")
    parser.add_argument("--parent", type=int, required=True)
    parser.add_argument("--timeout", type=float, required=True)
    parser.add_argument("--status", required=True)
    parser.add_argument("command", nargs=argparse.REMAINDER)
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("no command")
    return _supervise(args.parent, args.timeout, Path(args.status), command)


if __name__ == "__main__":  # pragma: no cover - runs as a child process
    sys.exit(main())
