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
def atomic_path(path: str | Path, record: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it into place only on success.

    Works for files and directories. A directory output replaces the directory at ``path``
    only where that is its own earlier output: it holds the same record file as the new
    output (:data:`RECORD_FILES`), or only entries the new output writes too
    (``--out-dir data`` by mistake must not delete the recordings in it). A file
    output never replaces a directory. Either refusal is an InputError, and on any exception
    the temporary is removed and ``path`` is left as it was. A directory output that names
    its ``record`` file is checked before its work too: a folder with entries but no such
    record is refused at once, not after a whole simulation or SLAM run.
    """
    target = Path(path)
    if record is not None:
        refuse_foreign_folder(target, record)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary_sibling(target)
    _remove(tmp)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{target}: the writer produced nothing")
        if target.is_dir() and not target.is_symlink():
            if not tmp.is_dir():  # a file output never replaces a directory (and its files)
                from lightning_pipe.errors import InputError

                raise InputError(target, "is a directory; the output is a file")
            _refuse_foreign_entries(target, tmp)
            shutil.rmtree(target)
        os.replace(tmp, target)
    except BaseException:
        _remove(tmp)
        raise


#: Entries Snakemake itself puts into a directory output (its completion timestamp).
_WORKFLOW_ENTRIES = (".snakemake_timestamp",)
#: The record a directory output of this package writes about itself (a SLAM run's status,
#: rendered frames' provenance, a simulator tree's manifest): a folder holding the same
#: record as the replacement is an earlier output of the same kind, even with other entries
#: (a run that failed this time writes no trajectory; a smaller simulation fewer scenes).
RECORD_FILES = ("status.json", "render.json", "manifest.json")


def refuse_foreign_folder(target: Path, record: str) -> None:
    """InputError, before any work, when ``target`` is a folder holding entries but not the
    ``record`` file of the output about to replace it (so not an earlier output of it)."""
    from lightning_pipe.errors import InputError

    if not target.is_dir() or target.is_symlink() or (target / record).is_file():
        return
    foreign = sorted(entry.name for entry in target.iterdir()
                     if entry.name not in _WORKFLOW_ENTRIES)
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3
                                          else "")
        raise InputError(target, f"holds {shown} but no {record}, so it is not an earlier "
                                 f"output of this command; choose a new or empty folder, or "
                                 f"remove it first")


def _refuse_foreign_entries(target: Path, replacement: Path) -> None:
    """InputError when ``target`` holds an entry that ``replacement`` does not write, unless
    both hold the same record file: replacing it would delete something this output did not
    write."""
    from lightning_pipe.errors import InputError

    written = {entry.name for entry in replacement.iterdir()}
    if any(name in written and (target / name).is_file() for name in RECORD_FILES):
        return
    foreign = sorted(entry.name for entry in target.iterdir()
                     if entry.name not in written and entry.name not in _WORKFLOW_ENTRIES)
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3
                                          else "")
        raise InputError(target, f"holds {shown}, which this output does not write; "
                                 f"choose a new or empty folder, or remove it first")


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


#: Command-line arguments that name what a command writes (``--out``, ``--log``, …).
OUTPUT_ARGUMENTS = ("out", "out_stem", "out_dir", "log_csv", "figure", "log")


def named_paths(value: object) -> list[Path]:
    """The existing paths an argument's value names: a path, ``NAME=PATH``, ``NAME=A,B``,
    or a list of those (the forms the commands take)."""
    if isinstance(value, list | tuple):
        return [p for item in value for p in named_paths(item)]
    if not isinstance(value, str | Path):
        return []
    text = str(value)
    if text.lstrip().startswith(("{", "[")):  # a JSON argument (--params), not a path
        return []
    pieces = [text, *text.split("=", 1)[1:]]
    pieces += [part for piece in pieces[1:] for part in piece.split(",")]
    return [Path(p) for p in dict.fromkeys(pieces) if p and _exists(Path(p))]


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # a word too long to be a file name, say
        return False


def refuse_outputs_over_inputs(arguments: dict[str, object]) -> None:
    """InputError when an output argument names a file that another argument reads
    (``oracle --scores S --out S`` would replace the score cache with a schedule)."""
    outputs = [Path(str(v)) for k, v in arguments.items()
               if k in OUTPUT_ARGUMENTS and isinstance(v, str | Path)]
    inputs = [p for k, v in arguments.items() if k not in OUTPUT_ARGUMENTS
              for p in named_paths(v) if p.is_file()]
    refuse_overwriting_inputs(inputs, outputs, file_outputs=False)
