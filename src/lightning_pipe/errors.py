"""Errors the command line turns into one clear line and a non-zero exit."""

from __future__ import annotations

from pathlib import Path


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
