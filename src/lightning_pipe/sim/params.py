"""Checking the simulator's ``--params`` JSON: every bad value names its key.

The generic checks (JSON object, unknown keys, numbers, booleans, sensor fields) are the
ground floor's (:mod:`lightning_pipe.params`), shared with ingest, so a parameter means and is
checked the same on both sides of the data.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from lightning_pipe.errors import ConfigError
from lightning_pipe.formats.rosbag import Topics
from lightning_pipe.params import get_bool, get_number, sensor_overrides
from lightning_pipe.sensor import CFA_PATTERNS, SensorModel
from lightning_pipe.sim.scenarios import scenario_names
from lightning_pipe.sim.writers import STATIC_LEVELS, SequenceSettings

SEQUENCE_PARAMS = {"width", "height", "focal_px", "stereo", "baseline_m", "noise", "frames",
                   "sensor", "topics"}
STATIC_PARAMS = {"levels", "sensor", "scenarios", "ambient_jitter"}
MIT_PARAMS = {"scenarios", "ambient_jitter"}
DNG_MIN_SIDE = 22  # LibRaw refuses smaller RAW images


def check_size(width: Any, height: Any, even: bool = True, minimum: int = 8
               ) -> tuple[int, int]:
    w = get_number({"width": width}, "width", None, minimum=minimum, integer=True)
    h = get_number({"height": height}, "height", None, minimum=minimum, integer=True)
    if even and (w % 2 or h % 2):
        raise ConfigError("width" if w % 2 else "height",
                          f"must be even (2x2 Bayer mosaic), got {w}x{h}")
    return w, h


def build_sensor(params: Mapping[str, Any]) -> SensorModel:
    """SensorModel defaults overridden by the ``sensor`` block (CFA allowed: we make data)."""
    block = params.get("sensor")
    if block is None:
        return SensorModel()
    if not isinstance(block, dict):
        raise ConfigError("sensor", f"must be a mapping of sensor fields, got {block!r}")
    block = dict(block)
    cfa = block.pop("cfa", SensorModel.cfa)
    if cfa not in CFA_PATTERNS:
        raise ConfigError("sensor.cfa", f"must be one of {list(CFA_PATTERNS)}, got {cfa!r}")
    values = sensor_overrides({"sensor": block})
    try:
        return SensorModel(**{**values, "cfa": cfa})
    except (TypeError, ValueError) as exc:
        raise ConfigError("sensor", f"inconsistent sensor values: {exc}") from exc


def check_level(level: Any, key: str = "level") -> float:
    return get_number({key: level}, key, None, minimum=0.0, maximum=1.0)


def sequence_settings(params: Mapping[str, Any]) -> SequenceSettings:
    width, height = check_size(params.get("width", 320), params.get("height", 240))
    return SequenceSettings(
        width=width, height=height,
        focal_px=get_number(params, "focal_px", None, minimum=1.0),
        stereo=get_bool(params, "stereo", True),
        baseline_m=get_number(params, "baseline_m", 0.12, minimum=0.0, strict_min=True),
        noise=get_bool(params, "noise", True),
        frames=get_number(params, "frames", None, minimum=2, integer=True),
        sensor=build_sensor(params),
        topics=Topics.from_json(params.get("topics"), key="topics"),
    )


def check_levels(params: Mapping[str, Any]) -> tuple[float, ...]:
    levels = params.get("levels", list(STATIC_LEVELS))
    if not isinstance(levels, list) or not levels:
        raise ConfigError("levels", f"must be a non-empty list of levels, got {levels!r}")
    out = tuple(check_level(v, "levels") for v in levels)
    if len(set(out)) != len(out):
        raise ConfigError("levels", f"levels repeat: {list(out)}")
    for v in out:
        if abs(round(v * 100) - v * 100) > 1e-6:
            raise ConfigError("levels", f"{v} is not a whole percent (files are named by percent)")
    return out


def check_scenarios(params: Mapping[str, Any]) -> tuple[str, ...]:
    names = params.get("scenarios", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ConfigError("scenarios", f"must be a list of scenario names, got {names!r}")
    unknown = [n for n in names if n not in scenario_names()]
    if unknown:
        raise ConfigError("scenarios", f"unknown {unknown}; known: {list(scenario_names())}")
    return tuple(names)


def check_jitter(params: Mapping[str, Any]) -> tuple[float, float]:
    value = params.get("ambient_jitter", [0.5, 2.0])
    if (not isinstance(value, list) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
            or not 0 < value[0] <= value[1]):
        raise ConfigError("ambient_jitter", f"must be [low, high] with 0 < low <= high, "
                                            f"got {value!r}")
    return float(value[0]), float(value[1])


def check_scenario(name: Any) -> str:
    if name not in scenario_names():
        raise ConfigError("scenario", f"unknown scenario {name!r}; known: {list(scenario_names())}")
    return str(name)
