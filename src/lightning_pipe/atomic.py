"""Outputs appear whole or not at all: write beside the target, then rename."""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path


def _temporary_sibling(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it into place only on success.

    Works for files and directories. On any exception the temporary is removed and
    nothing is left at ``path`` from this attempt.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary_sibling(target)
    _remove(tmp)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{target}: the writer produced nothing")
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(tmp, target)
    except BaseException:
        _remove(tmp)
        raise


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists() or path.is_symlink():
        path.unlink()


def _same(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def refuse_overwriting_inputs(inputs: Iterable[str | Path], outputs: Iterable[str | Path],
                              file_outputs: bool = True) -> None:
    """InputError when an output is one of the inputs, or two outputs are one file, or (for
    ``file_outputs``) an output is an existing directory, which ``atomic_path`` would replace.

    ``--out X --bag X`` would replace the recording with its own frame table; checked by
    resolved path and by inode (hard links, symlinks), before anything is read.
    """
    from lightning_pipe.errors import InputError

    ins = [Path(p) for p in inputs]
    outs = [Path(p) for p in outputs]
    for i, out in enumerate(outs):
        if file_outputs and out.is_dir() and not out.is_symlink():
            raise InputError(out, "is a directory; the output is a file")
        for src in ins:
            if out.resolve() == src.resolve() or _same(out, src):
                raise InputError(out, f"output is the input {src}; choose another --out")
        for other in outs[:i]:
            if out.resolve() == other.resolve() or _same(out, other):
                raise InputError(out, f"given twice as an output (also {other})")


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write a small text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
