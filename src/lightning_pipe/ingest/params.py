"""Checking the ``--params`` JSON of the ingest commands: every bad value names its key."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.params import parse_json_object
from lightning_pipe.sensor import SensorModel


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


def build_sensor(source: str | Path, overrides: Mapping[str, float],
                 recorded: Mapping[str, Any], cfa: str | None, log: Any) -> SensorModel:
    """A SensorModel from the user's values first, then the recording's, else defaults.

    Black and white level have no defaults: without them the linear unit is undefined,
    so their absence is an InputError saying where they could have come from.
    """
    values: dict[str, Any] = {}
    for name in SENSOR_FIELDS:
        if name in overrides:
            values[name] = overrides[name]
        elif recorded.get(name) is not None:
            values[name] = recorded[name]
    missing = [n for n in ("black_level", "white_level") if n not in values]
    if missing:
        raise InputError(source, f"sensor {' and '.join(missing)} unknown: give them in the "
                                 "params' 'sensor' block or record them in the data")
    if "bit_depth" not in values:
        values["bit_depth"] = max(8, math.ceil(math.log2(int(values["white_level"]) + 1)))
    for name in ("full_well_e", "read_noise_e"):
        if name not in values:
            values[name] = getattr(SensorModel, name)
            log.warning("%s: sensor %s unknown, using the default %s", source, name, values[name])
    values["cfa"] = cfa or recorded.get("cfa") or SensorModel.cfa
    try:
        return SensorModel(**values)
    except (TypeError, ValueError) as exc:
        raise InputError(source, f"inconsistent sensor values {values}: {exc}") from exc


def file_fingerprint(path: str | Path) -> dict[str, Any]:
    """``{path, sha256, size}`` of an input file, recorded so outputs name their source."""
    path = Path(path)
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return {"path": str(path), "sha256": digest.hexdigest(), "size": path.stat().st_size}
