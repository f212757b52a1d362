"""The ``lightning-pipe`` command line: one subcommand per pipeline stage.

Each stage lives in its own subpackage and registers its subcommands through a
``register(subparsers, common)`` function in ``<stage>/cli.py``; heavy imports happen
inside the command, so ``lightning-pipe --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence

from lightning_pipe import __version__
from lightning_pipe.atomic import refuse_outputs_over_inputs
from lightning_pipe.errors import LightningError, first_line

log = logging.getLogger("lightning_pipe")

# Modules that register subcommands, in pipeline order.
STAGE_MODULES = (
    "lightning_pipe.sim.cli",
    "lightning_pipe.ingest.cli",
    "lightning_pipe.clid.cli",
    "lightning_pipe.scores.cli",
    "lightning_pipe.oracle.cli",
    "lightning_pipe.slam.cli",
    "lightning_pipe.evaluation.cli",
    "lightning_pipe.tuning.cli",
    "lightning_pipe.policy.cli",
    "lightning_pipe.report.cli",
)
# Stages whose commands run torch: their thread count is set before the command starts.
TORCH_STAGES = frozenset({"lightning_pipe.clid.cli", "lightning_pipe.policy.cli"})


def _common_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--log", help="also write log lines to this file")
    common.add_argument("--threads", type=int, default=1,
                        help="threads for numeric libraries (torch, OpenCV); default 1")
    common.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return common


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lightning-pipe",
        description="Lightning: adaptive illumination control for robot perception.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="<stage>", required=True)
    common = _common_parser()
    for name in STAGE_MODULES:
        # A stage that fails to import is an error (never a silently missing command).
        module = importlib.import_module(name)
        before = set(subparsers.choices)
        module.register(subparsers, common)
        if name in TORCH_STAGES:
            for command in set(subparsers.choices) - before:
                subparsers.choices[command].set_defaults(uses_torch=True)
    return parser


def _configure(args: argparse.Namespace) -> None:
    level = logging.DEBUG if args.verbose else logging.INFO
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if args.log:
        os.makedirs(os.path.dirname(os.path.abspath(args.log)), exist_ok=True)
        handlers.append(logging.FileHandler(args.log, mode="a"))
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s", "%H:%M:%S")
    for h in handlers:
        h.setFormatter(fmt)
    root = logging.getLogger("lightning_pipe")
    root.handlers[:] = handlers
    root.setLevel(level)
    threads = max(1, int(args.threads))
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    try:
        import cv2

        cv2.setNumThreads(threads)
    except ImportError:  # pragma: no cover - OpenCV is a hard dependency
        pass
    if "torch" in sys.modules or getattr(args, "uses_torch", False):
        import torch

        torch.set_num_threads(threads)


def _os_error_line(exc: OSError) -> str:
    """``<file>: <problem>`` of an OSError (the file is the one the system call named)."""
    problem = exc.strerror or str(exc)
    name = exc.filename if exc.filename is not None else None
    if name is None:
        return problem
    if exc.filename2 is not None:
        return f"{os.fsdecode(name)} -> {os.fsdecode(exc.filename2)}: {problem}"
    return f"{os.fsdecode(name)}: {problem}"


def _terminated(signum: int, frame: object) -> None:
    """SIGTERM raises where the command is, so that its temporary outputs are removed."""
    from lightning_pipe.slam.process import Terminated

    raise Terminated(f"signal {signum}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command. Every failure the user can act on is one line on stderr and exit 2:
    ``lightning-pipe <stage>: error: <file or key>: <problem>``; nothing is half-written
    (outputs are moved into place only when whole, see ``atomic.py``)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        _configure(args)
    except OSError as exc:  # e.g. --log under a file
        print(f"lightning-pipe {args.command}: error: {_os_error_line(exc)}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    previous = signal.signal(signal.SIGTERM, _terminated) \
        if threading.current_thread() is threading.main_thread() else None
    try:
        refuse_outputs_over_inputs(vars(args))
        result = args.func(args)
    except LightningError as exc:
        return _fail(args.command, str(exc))
    except OSError as exc:  # unwritable directory, a file where a directory should be, ...
        return _fail(args.command, _os_error_line(exc))
    except MemoryError:
        return _fail(args.command, "out of memory")
    except KeyboardInterrupt:
        return _fail(args.command, "interrupted", code=130)
    except BaseException as exc:
        if type(exc).__name__ == "Terminated":
            return _fail(args.command, "terminated (SIGTERM)", code=143)
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    log.debug("%s finished in %.1f s", args.command, time.perf_counter() - started)
    return int(result or 0)


def _fail(command: str, message: str, code: int = 2) -> int:
    """One line on stderr, whatever the message: a library's multi-line text is cut."""
    message = first_line(message)
    log.error("%s", message)
    print(f"lightning-pipe {command}: error: {message}", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
