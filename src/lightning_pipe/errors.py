"""Errors the command line turns into one clear line and a non-zero exit."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class LightningError(Exception):
    """Base class: an error the user can act on (bad input, bad config)."""


class InputError(LightningError):
    """A file that cannot be used, named together with what is wrong with it."""

    def __init__(self, path: str | Path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class ConfigError(LightningError):
    """A configuration value that cannot be used, named by its key."""

    def __init__(self, key: str, problem: str):
        self.key = key
        self.problem = problem
        super().__init__(f"config key '{key}': {problem}")


def first_line(error: BaseException | str) -> str:
    """The first line of an error's text, marked when more followed: libraries (torch's
    unpickler, YAML) explain at length over many lines, and an error here is one line."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if not lines:
        return error if isinstance(error, str) else type(error).__name__
    return lines[0] + (" …" if len(lines) > 1 else "")


def read_text_input(path: str | Path) -> str:
    """A text input's contents; bytes that are not UTF-8 are an InputError naming the file
    (Python's UnicodeDecodeError names neither the file nor what to do)."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(path, f"not a text file (not UTF-8: {exc.reason} at byte "
                               f"{exc.start})") from exc


def refuse_non_finite(path: str | Path, labels: np.ndarray | list[object], what: str,
                      **arrays: np.ndarray) -> None:
    """InputError naming the first row of any of ``arrays`` that holds NaN or infinity.

    ``labels[i]`` names row i (a frame index, a scene). One NaN pixel in a frame would pass
    the camera model's clip unnoticed, come out of the 8-bit conversion as black, and reach
    SLAM or a score as a real image; the readers of frames refuse it where they read it.
    """
    for name, values in arrays.items():
        flat = np.asarray(values).reshape(len(values), -1)
        bad = ~np.isfinite(flat).all(axis=1)
        if bad.any():
            raise InputError(path, f"{what} {labels[int(np.argmax(bad))]}: {name} holds NaN "
                                   f"or infinite values")
