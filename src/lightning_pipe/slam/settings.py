"""ORB-SLAM3 settings files (OpenCV YAML, ``File.version: "1.0"``) and the SLAM stage params.

ORB-SLAM3 calls ``exit()`` on a bad settings file instead of raising, so every value is
checked here and written with the type ORB-SLAM3 insists on (``Camera.fps`` integer, reals
with a decimal point). A stereo rig is written as two identical ``PinHole`` cameras plus
``Stereo.T_c1_c2`` (the right camera's pose in the left frame, ``[I | (b, 0, 0)]``):
``Camera.type: "Rectified"`` segfaults in the pyorbslam3 build. ``Viewer.*`` keys are
written although no viewer runs (some code paths read them unconditionally).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lightning_pipe.atomic import write_text_atomic
from lightning_pipe.errors import ConfigError
from lightning_pipe.params import check_block
from lightning_pipe.params import defaults as schema_defaults

MODES = ("mono", "stereo")
BACKENDS = ("orbslam3", "external")

# The stage's own keys of the ``slam`` block; every default comes from the config schema
# (lightning_pipe/schemas/config.schema.yaml), the workflow-only keys are left out.
WORKFLOW_KEYS = ("sweep_repeats", "threads", "vocabulary", "vocabulary_path")
DEFAULTS: dict[str, Any] = {k: v for k, v in schema_defaults("slam").items()
                            if k not in WORKFLOW_KEYS}


def _number(params: Mapping[str, Any], key: str, name: str, lo: float, hi: float = math.inf,
            integer: bool = False) -> None:
    value = params[key]
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if integer:
        ok = ok and float(value).is_integer()
    if not ok or not lo <= value <= hi:
        kind = "an integer" if integer else "a number"
        raise ConfigError(name, f"must be {kind} in [{lo}, {hi}], got {value!r}")


def slam_params(raw: Mapping[str, Any] | None, prefix: str = "slam.") -> dict[str, Any]:
    """The SLAM stage's params merged over the defaults and checked (ConfigError by key)."""
    raw = dict(raw or {})
    for key in WORKFLOW_KEYS:
        if key in raw:
            raise ConfigError(f"{prefix}{key}", "a workflow key, not a parameter of the command")
    params = check_block("slam", raw, prefix=prefix.rstrip("."))
    for key in WORKFLOW_KEYS:
        params.pop(key, None)
    if params["backend"] not in BACKENDS:
        raise ConfigError(f"{prefix}backend", f"must be one of {BACKENDS}")
    if params["mode"] not in MODES:
        raise ConfigError(f"{prefix}mode", f"must be one of {MODES}")
    _number(params, "repeats", f"{prefix}repeats", 1, 100, integer=True)
    _number(params, "seed", f"{prefix}seed", 0, 2**31 - 1, integer=True)
    if params["timeout_s"] is not None:
        _number(params, "timeout_s", f"{prefix}timeout_s", 0.1, 86400.0)
    if params["stall_s"] is not None:
        _number(params, "stall_s", f"{prefix}stall_s", 1.0, 86400.0)
    _number(params, "stereo_th_depth", f"{prefix}stereo_th_depth", 1.0, 1000.0)
    if params["pace_ms"] is not None:
        _number(params, "pace_ms", f"{prefix}pace_ms", 0.0, 10000.0)
    if params["fps"] is not None:
        _number(params, "fps", f"{prefix}fps", 1, 1000, integer=True)
    if not isinstance(params["sensor_noise"], bool):
        raise ConfigError(f"{prefix}sensor_noise", "must be true or false")
    orb = params["orb"]
    _number(orb, "n_features", f"{prefix}orb.n_features", 50, 20000, integer=True)
    _number(orb, "scale_factor", f"{prefix}orb.scale_factor", 1.01, 4.0)
    _number(orb, "n_levels", f"{prefix}orb.n_levels", 1, 16, integer=True)
    _number(orb, "ini_th_fast", f"{prefix}orb.ini_th_fast", 1, 255, integer=True)
    _number(orb, "min_th_fast", f"{prefix}orb.min_th_fast", 1, 255, integer=True)
    ext = params["external"]
    if params["backend"] == "external":
        for key in ("command", "trajectory"):
            if not isinstance(ext[key], str) or not ext[key].strip():
                raise ConfigError(f"{prefix}external.{key}",
                                  "the external backend needs a command and a trajectory path")
        if ext["timestamps"] not in ("index_fps", "seconds"):
            raise ConfigError(f"{prefix}external.timestamps", "must be 'index_fps' or 'seconds'")
        _number(ext, "fps", f"{prefix}external.fps", 0.001, 10000.0)
        if not isinstance(ext["env"], Mapping):
            raise ConfigError(f"{prefix}external.env", "must be a mapping of strings")
        if params["mode"] != "mono":  # it gets the left images and a calibration, no baseline
            raise ConfigError(f"{prefix}mode", "the external backend runs monocular (it is "
                                               "given the left images only): set mode: mono, "
                                               "so its trajectory is aligned with scale")
    return params


def pace_seconds(params: Mapping[str, Any]) -> float:
    """Seconds per frame the tracker is fed at (see ``pace_ms``)."""
    if params["pace_ms"] is not None:
        return float(params["pace_ms"]) / 1000.0
    return 0.030 if params["mode"] == "mono" else 0.0


def _real(value: float) -> str:
    """A YAML real OpenCV reads as real (ORB-SLAM3 rejects ints where it wants floats)."""
    text = repr(float(value))
    return text if any(c in text for c in ".eE") else text + ".0"


def orbslam3_settings_text(intrinsics: Mapping[str, float], width: int, height: int,
                           fps: int, params: Mapping[str, Any],
                           baseline_m: float | None = None) -> str:
    """The settings file for a monocular run, or stereo when ``baseline_m`` is given."""
    for key in ("fx", "fy", "cx", "cy"):
        value = intrinsics.get(key)
        if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"intrinsics.{key} must be a positive number, got {value!r}")
    orb = params["orb"]
    cameras = [1] if baseline_m is None else [1, 2]
    lines = ["%YAML:1.0", "---", 'File.version: "1.0"', 'Camera.type: "PinHole"']
    for c in cameras:
        lines += [f"Camera{c}.fx: {_real(intrinsics['fx'])}",
                  f"Camera{c}.fy: {_real(intrinsics['fy'])}",
                  f"Camera{c}.cx: {_real(intrinsics['cx'])}",
                  f"Camera{c}.cy: {_real(intrinsics['cy'])}"]
    lines += [f"Camera.width: {int(width)}", f"Camera.height: {int(height)}",
              f"Camera.fps: {int(fps)}", "Camera.RGB: 0"]
    if baseline_m is not None:
        if not math.isfinite(baseline_m) or baseline_m <= 0:
            raise ValueError(f"stereo baseline must be positive, got {baseline_m!r}")
        lines += ["Stereo.T_c1_c2: !!opencv-matrix", "  rows: 4", "  cols: 4", "  dt: f",
                  f"  data: [1.0, 0.0, 0.0, {_real(baseline_m)}, 0.0, 1.0, 0.0, 0.0, "
                  "0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]",
                  f"Stereo.ThDepth: {_real(params['stereo_th_depth'])}"]
    lines += [f"ORBextractor.nFeatures: {int(orb['n_features'])}",
              f"ORBextractor.scaleFactor: {_real(orb['scale_factor'])}",
              f"ORBextractor.nLevels: {int(orb['n_levels'])}",
              f"ORBextractor.iniThFAST: {int(orb['ini_th_fast'])}",
              f"ORBextractor.minThFAST: {int(orb['min_th_fast'])}"]
    lines += ["Viewer.KeyFrameSize: 0.05", "Viewer.KeyFrameLineWidth: 1.0",
              "Viewer.GraphLineWidth: 0.9", "Viewer.PointSize: 2.0", "Viewer.CameraSize: 0.08",
              "Viewer.CameraLineWidth: 3.0", "Viewer.ViewpointX: 0.0",
              "Viewer.ViewpointY: -0.7", "Viewer.ViewpointZ: -1.8", "Viewer.ViewpointF: 500.0"]
    return "\n".join(lines) + "\n"


def write_orbslam3_settings(path: str | Path, *args: Any, **kwargs: Any) -> None:
    write_text_atomic(path, orbslam3_settings_text(*args, **kwargs))
