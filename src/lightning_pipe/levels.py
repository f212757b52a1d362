"""Light levels and their names: the one place a level in [0, 1] becomes a file name.

Recordings, references and constant schedules are named by whole percent with three digits
(``ref050``, ``real100``, ``const030``) so that names sort by level and a level that is not a
whole percent cannot silently collide with its neighbour. The workflow (file names), the
oracle (constant baselines) and the policy (its fixed-level runs) share these helpers.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import defaults

# The paper's candidate set K = {0, 0.1, ..., 1} (the schema's ``levels`` default): the
# default wherever levels are not given.
DEFAULT_LEVELS: tuple[float, ...] = tuple(float(v) for v in defaults("levels"))
CONSTANT_PREFIX = "const"
_CONSTANT = re.compile(rf"^{CONSTANT_PREFIX}(\d{{3}})$")


def level_key(level: float) -> float:
    """A light level as a lookup key: a table's float32 0.3 (0.30000001) and the config's
    0.3 give the same key (levels are whole percents; 4 decimals leave room to spare)."""
    return round(float(level), 4)


def level_tag(prefix: str, level: float) -> str:
    """``level_tag('ref', 0.5) == 'ref050'``: recordings named by percent, three digits."""
    key = level_key(level)  # the float32 levels of tables and Params (0.30000001) are 0.3
    percent = round(key * 100)
    if not 0 <= percent <= 100 or abs(percent - key * 100) > 1e-9:
        raise ConfigError("levels", f"{level} is not a whole percent in [0, 1]")
    return f"{prefix}{percent:03d}"


def constant_name(level: float) -> str:
    """``constant_name(0.5) == 'const050'``: the name of the constant schedule at ``level``."""
    return level_tag(CONSTANT_PREFIX, level)


def constant_level(name: str) -> float:
    """``constant_level('const050') == 0.5``."""
    match = _CONSTANT.match(name)
    if not match or int(match.group(1)) > 100:
        raise ConfigError("schedule", f"'{name}' is not a constant schedule name (const000..const100)")
    return int(match.group(1)) / 100.0


def level_index_of(level: float, levels: Sequence[float] | np.ndarray, key: str = "level") -> int:
    """Index of ``level`` in ``levels``; a level that is not a candidate is a config error."""
    candidates = np.asarray(levels, np.float64)
    i = int(np.argmin(np.abs(candidates - level)))
    if abs(candidates[i] - level) > 1e-6:
        raise ConfigError(key, f"{level} is not one of the levels {candidates.tolist()}")
    return i
