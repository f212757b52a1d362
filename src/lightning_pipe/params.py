"""The ``--params`` argument of every stage: one JSON object (the stage's config block),
and the checks of its values. Every bad value is a ConfigError naming its full key
(``scores.matcher.nfeatures``); unknown keys are refused so typos cannot pass.

Two styles live here until the schema-driven checker replaces both: :class:`Params`
(a block with a key prefix, used by scores, oracle and the baselines) and the functions
``get_number`` … (flat mappings, used by ingest and sim).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, overload

import numpy as np

from lightning_pipe.errors import ConfigError
from lightning_pipe.levels import DEFAULT_LEVELS


def parse_json_object(text: str | None, key: str = "params") -> dict[str, Any]:
    """A JSON object from the command line (empty when absent); ConfigError naming ``key``."""
    if text is None or not text.strip():
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(key, f"not valid JSON ({exc})") from exc
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(key, f"must be a JSON object, got {type(value).__name__}")
    return value


def parse_params(text: str | None, allowed: set[str]) -> dict[str, Any]:
    """Parse ``--params``; refuse non-objects and unknown keys (typos must not pass silently)."""
    params = parse_json_object(text)
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise ConfigError(unknown[0], f"unknown parameter; known: {sorted(allowed)}")
    return params


def get_number(params: Mapping[str, Any], key: str, default: float | None, *,
               minimum: float | None = None, maximum: float | None = None,
               integer: bool = False, strict_min: bool = False) -> Any:
    """A numeric parameter (None stays None when the default is None)."""
    value = params.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(key, f"must be a number, got {value!r}")
    if integer and (not float(value).is_integer()):
        raise ConfigError(key, f"must be an integer, got {value!r}")
    if not math.isfinite(float(value)):
        raise ConfigError(key, f"must be finite, got {value!r}")
    if minimum is not None and (value < minimum or (strict_min and value == minimum)):
        raise ConfigError(key, f"must be {'>' if strict_min else '>='} {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ConfigError(key, f"must be <= {maximum}, got {value!r}")
    return int(value) if integer else float(value)


def get_bool(params: Mapping[str, Any], key: str, default: bool) -> bool:
    value = params.get(key, default)
    if not isinstance(value, bool):
        raise ConfigError(key, f"must be true or false, got {value!r}")
    return value


def get_choice(params: Mapping[str, Any], key: str, default: str, choices: tuple[str, ...]) -> str:
    value = params.get(key, default)
    if value not in choices:
        raise ConfigError(key, f"must be one of {list(choices)}, got {value!r}")
    return str(value)


SENSOR_FIELDS = ("bit_depth", "black_level", "white_level", "full_well_e", "read_noise_e")


def sensor_overrides(params: Mapping[str, Any], key: str = "sensor") -> dict[str, float]:
    """The ``sensor`` parameter: a partial mapping of SensorModel fields given by the user."""
    block = params.get(key)
    if block is None:
        return {}
    if not isinstance(block, dict):
        raise ConfigError(key, f"must be a mapping of sensor fields, got {block!r}")
    out: dict[str, float] = {}
    for name, value in block.items():
        if name not in SENSOR_FIELDS:
            raise ConfigError(f"{key}.{name}", f"unknown sensor field; known: {list(SENSOR_FIELDS)}"
                                               " (the CFA comes from the data)")
        integer = name in ("bit_depth", "black_level", "white_level")
        label = f"{key}.{name}"
        out[name] = get_number({label: value}, label, None, minimum=0, integer=integer)
    return out


class Params:
    """Typed, key-naming access to one block of parameters."""

    def __init__(self, data: Mapping[str, Any] | None, prefix: str):
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(prefix, f"must be a mapping, got {data!r}")
        self.data = dict(data)
        self.prefix = prefix

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def check_known(self, allowed: Iterable[str]) -> None:
        allowed = set(allowed)
        unknown = sorted(set(self.data) - allowed)
        if unknown:
            raise ConfigError(self.key(unknown[0]), f"unknown parameter; known: {sorted(allowed)}")

    def number(self, name: str, default: float | None, *, minimum: float | None = None,
               maximum: float | None = None, strict_min: bool = False) -> float:
        value = self.data.get(name, default)
        if value is None:
            raise ConfigError(self.key(name), "is required")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(self.key(name), f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(self.key(name), f"must be finite, got {value!r}")
        if minimum is not None and (value < minimum or (strict_min and value == minimum)):
            raise ConfigError(self.key(name),
                              f"must be {'>' if strict_min else '>='} {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise ConfigError(self.key(name), f"must be <= {maximum}, got {value!r}")
        return value

    def integer(self, name: str, default: int | None, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        value = self.number(name, default, minimum=minimum, maximum=maximum)
        if not value.is_integer():
            raise ConfigError(self.key(name), f"must be an integer, got {self.data.get(name)!r}")
        return int(value)

    def boolean(self, name: str, default: bool) -> bool:
        value = self.data.get(name, default)
        if not isinstance(value, bool):
            raise ConfigError(self.key(name), f"must be true or false, got {value!r}")
        return value

    def choice(self, name: str, default: str, choices: Sequence[str]) -> str:
        value = self.data.get(name, default)
        if value not in choices:
            raise ConfigError(self.key(name), f"must be one of {list(choices)}, got {value!r}")
        return str(value)

    @overload
    def string(self, name: str, default: str) -> str: ...

    @overload
    def string(self, name: str, default: None) -> str | None: ...

    def string(self, name: str, default: str | None) -> str | None:
        value = self.data.get(name, default)
        if value is not None and not isinstance(value, str):
            raise ConfigError(self.key(name), f"must be a string, got {value!r}")
        return value

    def block(self, name: str) -> Params:
        return Params(self.data.get(name), self.key(name))

    def levels(self, name: str = "levels") -> np.ndarray:
        """Candidate light levels: strictly increasing numbers in [0, 1], at least two."""
        value = self.data.get(name, list(DEFAULT_LEVELS))
        if not isinstance(value, list | tuple) or len(value) < 2 or any(
                isinstance(v, bool) or not isinstance(v, int | float) for v in value):
            raise ConfigError(self.key(name), f"must be a list of at least two numbers, got {value!r}")
        arr = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > 1:
            raise ConfigError(self.key(name), f"levels must lie in [0, 1], got {value!r}")
        if np.any(np.diff(arr) <= 0):
            raise ConfigError(self.key(name), f"levels must be strictly increasing, got {value!r}")
        return arr.astype(np.float32)
