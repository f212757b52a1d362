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
from lightning_pipe.params import filled, get_bool, get_number, sensor_overrides
from lightning_pipe.sensor import CFA_PATTERNS, SensorModel
from lightning_pipe.sim.procedural import PHOTOMETRY, SOURCE_KEYS, LightBalance, StillSource
from lightning_pipe.sim.scenarios import scenario_names
from lightning_pipe.sim.viewpoints import VIEWPOINTS
from lightning_pipe.sim.writers import STATIC_LEVELS, SequenceSettings

SEQUENCE_PARAMS = {"width", "height", "focal_px", "stereo", "baseline_m", "noise", "frames",
                   "sensor", "topics"}
# Where stills come from and how their light is balanced (lightning_pipe.sim.procedural).
SOURCE_PARAMS = set(SOURCE_KEYS)
STATIC_PARAMS = {"levels", "sensor"} | SOURCE_PARAMS
MIT_PARAMS = set(SOURCE_PARAMS)
DNG_MIN_SIDE = 22  # LibRaw refuses smaller RAW images


def check_size(width: Any, height: Any, even: bool = True, minimum: int = 8
               ) -> tuple[int, int]:
    w = get_number({"width": width}, "width", minimum=minimum, integer=True)
    h = get_number({"height": height}, "height", minimum=minimum, integer=True)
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
    return get_number({key: level}, key, minimum=0.0, maximum=1.0)


def sequence_settings(params: Mapping[str, Any]) -> SequenceSettings:
    """The simulator's camera: the config's ``sim`` block with the recording's stereo and
    topics, each default the schema's. ``focal_px`` is not filled: absent, it is 0.75 * width
    (the schema's 240 px is that at its 320 px), so a smaller camera by hand keeps its field
    of view."""
    params = filled("sim", params, skip=("focal_px",),
                    extra={"stereo": "recording.stereo", "topics": "recording.topics"})
    width, height = check_size(params["width"], params["height"])
    return SequenceSettings(
        width=width, height=height,
        focal_px=get_number(params, "focal_px", minimum=1.0, optional=True),
        stereo=get_bool(params, "stereo"),
        baseline_m=get_number(params, "baseline_m", minimum=0.0, strict_min=True),
        noise=get_bool(params, "noise"),
        frames=get_number(params, "frames", minimum=2, integer=True, optional=True),
        sensor=build_sensor(params),
        topics=Topics.from_json(params.get("topics"), key="topics"),
    )


def check_levels(params: Mapping[str, Any]) -> tuple[float, ...]:
    levels = params.get("levels", list(STATIC_LEVELS))  # STATIC_LEVELS: the schema's
    if not isinstance(levels, list) or not levels:
        raise ConfigError("levels", f"must be a non-empty list of levels, got {levels!r}")
    out = tuple(check_level(v, "levels") for v in levels)
    if len(set(out)) != len(out):
        raise ConfigError("levels", f"levels repeat: {list(out)}")
    for v in out:
        if abs(round(v * 100) - v * 100) > 1e-6:
            raise ConfigError("levels", f"{v} is not a whole percent (files are named by percent)")
    return out


def check_buildings(params: Mapping[str, Any]) -> tuple[str, ...]:
    names = params.get("buildings", [])  # absent: none (the schema's default)
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ConfigError("buildings", f"must be a list of scenario names, got {names!r}")
    unknown = [n for n in names if n not in scenario_names()]
    if unknown:
        raise ConfigError("buildings", f"unknown {unknown}; known: {list(scenario_names())}")
    return tuple(dict.fromkeys(names))


def _bounds(params: Mapping[str, Any], key: str, low: float, high: float | None
            ) -> tuple[float, float]:
    value = params.get(key)
    if (not isinstance(value, list) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
            or not low <= value[0] <= value[1] or (high is not None and value[1] >= high)
            or (low == 0 and value[0] <= 0)):
        limit = f" < {high}" if high is not None else ""
        raise ConfigError(key, f"must be [low, high] with {low} {'<' if low == 0 else '<='} low "
                               f"<= high{limit}, got {value!r}")
    return float(value[0]), float(value[1])


def still_source(params: Mapping[str, Any], block: str = "static") -> StillSource:
    """The still source of the static / MIT generators from their ``--params``: the source
    keys of the config's ``block`` (``static`` or ``mit``), each default the schema's."""
    params = filled(block, params)
    buildings = check_buildings(params)
    fraction = get_number(params, "building_fraction", minimum=0.0, maximum=1.0)
    if fraction > 0 and not buildings:
        raise ConfigError("building_fraction", "is > 0 but 'buildings' is empty")
    photometry = params.get("photometry")
    if photometry not in PHOTOMETRY:
        raise ConfigError("photometry", f"must be one of {list(PHOTOMETRY)}, got {photometry!r}")
    balance = LightBalance(share=_bounds(params, "share", 0.0, 1.0),
                           brightness=_bounds(params, "brightness", 0.0, None),
                           photometry=str(photometry))
    distance = _bounds(params, "distance_m", 0.3, None)
    viewpoints = params.get("viewpoints")
    if viewpoints not in VIEWPOINTS:
        raise ConfigError("viewpoints", f"must be one of {list(VIEWPOINTS)}, got {viewpoints!r}")
    return StillSource(buildings, fraction, distance, balance, str(viewpoints))


def check_scenario(name: Any) -> str:
    if name not in scenario_names():
        raise ConfigError("scenario", f"unknown scenario {name!r}; known: {list(scenario_names())}")
    return str(name)
