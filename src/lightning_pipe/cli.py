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
import sys
import time
from collections.abc import Sequence

from lightning_pipe import __version__
from lightning_pipe.errors import LightningError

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


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _configure(args)
    started = time.perf_counter()
    try:
        result = args.func(args)
    except LightningError as exc:
        log.error("%s", exc)
        print(f"lightning-pipe {args.command}: error: {exc}", file=sys.stderr)
        return 2
    log.debug("%s finished in %.1f s", args.command, time.perf_counter() - started)
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
