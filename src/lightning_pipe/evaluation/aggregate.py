"""Score SLAM run directories and aggregate repeats of one condition.

ORB-SLAM3 is not deterministic (thread timing), so each condition runs several times; the
condition's result is the per-run metrics plus their median and spread (min, max, quartiles).
Failed runs stay in: a run with no usable trajectory has C = 0 and WRMSE = +inf, so it
pulls the median C down and the median WRMSE up instead of silently disappearing.

JSON has no infinity: in ``results/eval/{seq}/{sched}.json`` a ``null`` WRMSE means +inf
(no usable trajectory; WRMSE is never undefined otherwise) and a ``null`` ATE means
undefined. :func:`read_condition` turns them back into ``inf`` / ``nan``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe import __version__
from lightning_pipe.atomic import write_text_atomic
from lightning_pipe.errors import ConfigError, InputError, read_text_input
from lightning_pipe.evaluation.metrics import (
    OK_STATE,
    associate,
    label_tracked_poses,
    light_and_power,
    score_trajectory,
    sustained_stretches,
)
from lightning_pipe.params import defaults as schema_defaults
from lightning_pipe.power import PowerModel
from lightning_pipe.trajectory import read_tum

# Every default comes from the config schema (evaluation block, power model).
EVAL_DEFAULTS: dict[str, Any] = {**schema_defaults("evaluation"), "power": schema_defaults("power")}
METRICS = ("C", "ATE", "WRMSE", "length_ratio", "tracked_fraction", "ATE_per_map", "C_per_map")


def eval_params(raw: Mapping[str, Any] | None, prefix: str = "evaluation.") -> dict[str, Any]:
    """Evaluation params over the defaults, checked (ConfigError naming the key)."""
    params = {**EVAL_DEFAULTS, "power": dict(EVAL_DEFAULTS["power"])}
    for key, value in (raw or {}).items():
        if key not in EVAL_DEFAULTS:
            raise ConfigError(f"{prefix}{key}", f"unknown key (known: {', '.join(EVAL_DEFAULTS)})")
        if key == "power":
            params["power"] = PowerModel.from_mapping(value, f"{prefix}power").to_json()
        else:
            params[key] = value
    mr = params["min_run"]
    if isinstance(mr, bool) or not isinstance(mr, int) or not 1 <= mr <= 10000:
        raise ConfigError(f"{prefix}min_run", f"must be an integer >= 1, got {mr!r}")
    md = params["max_time_diff_s"]
    if isinstance(md, bool) or not isinstance(md, int | float) or not 0 < md <= 10:
        raise ConfigError(f"{prefix}max_time_diff_s", f"must be a number in (0, 10], got {md!r}")
    return params


def read_states(path: str | Path) -> tuple[np.ndarray, list[str]]:
    """(timestamps (T,), states) of a run's ``states.csv``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "states file does not exist")
    lines = read_text_input(path).splitlines()
    if not lines or lines[0].split(",")[:3] != ["frame_index", "timestamp_s", "state"]:
        raise InputError(path, "first line must be 'frame_index,timestamp_s,state,...'")
    stamps, states = [], []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(",")
        try:
            stamps.append(float(parts[1]))
        except (IndexError, ValueError) as exc:
            raise InputError(path, f"line {number}: no timestamp ({exc})") from exc
        if len(parts) < 3 or not parts[2]:
            raise InputError(path, f"line {number}: no state")
        states.append(parts[2])
    t = np.asarray(stamps, np.float64)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError(path, "timestamps must be finite and strictly increasing")
    return t, states


def read_gt(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    t, poses = read_tum(path, ordered=True, what="ground-truth")  # duplicates: first kept
    if len(t) < 2:
        raise InputError(path, f"ground truth needs at least 2 poses, has {len(t)}")
    return t, poses[:, :3]


def score_files(gt: str | Path, est: str | Path, mode: str, states: str | Path | None,
                params: Mapping[str, Any]) -> dict[str, Any]:
    """Score an estimate TUM file (optionally with its per-frame states) against ground truth.

    The headline ``C``, ``ATE``, ``WRMSE`` follow the authors' protocol: one Sim(3) (SE(3)
    stereo) alignment of the *whole* estimate, exactly ``evo_ape tum GT EST -va -as``, and
    C from the path length of that aligned estimate over the whole ground truth's. Beside
    them, named as such: ``tracked_fraction`` (frames in sustained OK tracking / frames) and
    the per-map scores (``per_map``: each ORB-SLAM3 map aligned on its own, sustained
    stretches only) — so a reader can tell lost tracking from lost scale. Without per-frame
    states (an external engine) the tracked fraction is the share of frames with a pose: an
    engine that writes keyframes only reports its keyframe share there, not its tracking.
    """
    gt_t, gt_xyz = read_gt(gt)
    est_t, est_poses = read_tum(est)
    if len(est_t) and np.any(np.diff(est_t) <= 0):
        raise InputError(est, "estimate timestamps are not strictly increasing")
    headline = score_trajectory(gt_t, gt_xyz, est_t, est_poses[:, :3], mode, None, None,
                                params["max_time_diff_s"])
    out = headline.to_json()
    if states is not None:
        st_t, st = read_states(states)
        groups, stretches = label_tracked_poses(est_t, st_t, st, params["min_run"])
        per_map = score_trajectory(gt_t, gt_xyz, est_t, est_poses[:, :3], mode, groups,
                                   stretches, params["max_time_diff_s"])
        ok = np.array([s == OK_STATE for s in st], dtype=bool)
        tracked = int((sustained_stretches(ok, params["min_run"]) >= 0).sum())
        fraction = tracked / len(gt_t)
    else:
        per_map = headline
        fraction = min(1.0, len(associate(gt_t, est_t, params["max_time_diff_s"])[0]) / len(gt_t))
    pm = per_map.to_json()
    out["tracked_fraction"] = float(min(1.0, fraction))
    out["per_map"] = {k: pm[k] for k in ("C", "ATE", "WRMSE", "groups", "stretches",
                                          "poses_used")}
    out["ATE_per_map"] = pm["ATE"]
    out["C_per_map"] = pm["C"]
    return out


def score_run(run_dir: str | Path, gt: str | Path, params: Mapping[str, Any]) -> dict[str, Any]:
    """Metrics of one run directory (its status decides the mode and whether states count)."""
    run_dir = Path(run_dir)
    status_path = run_dir / "status.json"
    if not status_path.is_file():
        raise InputError(run_dir, "not a SLAM run directory (no status.json)")
    try:
        status = json.loads(status_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(status_path, f"not valid JSON ({exc})") from exc
    if not isinstance(status, dict):
        raise InputError(status_path, f"must be a JSON object, got {type(status).__name__}")
    for key in ("ok", "mode"):
        if key not in status:
            raise InputError(status_path, f"lacks '{key}'")
    if not isinstance(status["ok"], bool):
        raise InputError(status_path, f"'ok' must be true or false, got {status['ok']!r}")
    if status["mode"] not in ("mono", "stereo"):
        raise InputError(status_path, f"'mode' must be 'mono' or 'stereo', got "
                                      f"{status['mode']!r}")
    states = run_dir / "states.csv" if status.get("per_frame_states", True) else None
    metrics = score_files(gt, run_dir / "trajectory.tum", status["mode"], states, params)
    return {"run": str(run_dir), "repeat": status.get("repeat"), "run_ok": status["ok"],
            "reason": status.get("reason", ""), "mode": status["mode"],
            "backend": status.get("backend"), "frames_total": status.get("frames_total"),
            "frames_ok": status.get("frames_ok"),
            "input_light_mean": (status.get("input") or {}).get("light_mean"), **metrics}


def read_levels(path: str | Path) -> np.ndarray:
    """Per-frame light levels of a schedule, or of a frame table (recorded/online runs)."""
    from lightning_pipe.frames import FRAMES_KIND, FrameTable
    from lightning_pipe.schedules import SCHEDULE_KIND, read_schedule
    from lightning_pipe.store import TensorTableReader

    kind = TensorTableReader(path).kind
    if kind == SCHEDULE_KIND:
        levels = read_schedule(path).level.astype(np.float64)
    elif kind == FRAMES_KIND:
        levels = FrameTable(path).levels.astype(np.float64)
    else:
        raise InputError(path, f"holds a '{kind}' table; expected a schedule or a frame table")
    if len(levels) == 0:
        raise InputError(path, "holds no rows")
    bad = ~np.isfinite(levels) | (levels < 0) | (levels > 1)
    if bad.any():
        raise InputError(path, f"row {int(np.flatnonzero(bad)[0])}: level not in [0, 1]")
    return levels


def quantile(sorted_values: np.ndarray, q: float) -> float:
    """Linear-interpolated quantile that tolerates +inf (numpy gives NaN for inf·0)."""
    pos = q * (len(sorted_values) - 1)
    lo, hi = sorted_values[int(np.floor(pos))], sorted_values[int(np.ceil(pos))]
    frac = pos - np.floor(pos)
    if frac == 0 or lo == hi:
        return float(lo)
    return float(lo + (hi - lo) * frac)


def spread(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """Median, min, max and quartiles over runs; +inf is kept, NaN/None left out and counted."""
    arr = np.asarray([np.nan if v is None else v for v in values], np.float64)
    kept = np.sort(arr[~np.isnan(arr)])
    out: dict[str, float | int | None] = {"n": int(len(kept)),
                                         "n_undefined": int(np.isnan(arr).sum()),
                                         "n_infinite": int(np.isinf(kept).sum())}
    if len(kept) == 0:
        return {**out, "median": None, "min": None, "max": None, "q25": None, "q75": None}
    return {**out, "median": quantile(kept, 0.5), "min": float(kept[0]),
            "max": float(kept[-1]), "q25": quantile(kept, 0.25), "q75": quantile(kept, 0.75)}


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def evaluate_condition(gt: str | Path, runs: Sequence[str | Path], schedule: str | Path,
                       params: Mapping[str, Any]) -> dict[str, Any]:
    """Per-run metrics of a condition's repeats, their median and spread, light and power."""
    if not runs:
        raise ConfigError("evaluation", "--runs needs at least one run directory")
    levels = read_levels(schedule)
    mu, power = light_and_power(levels, params["power"]["slope"], params["power"]["intercept"])
    per_run = [score_run(r, gt, params) for r in runs]
    modes = {r["mode"] for r in per_run}
    if len(modes) > 1:
        raise InputError(runs[0], f"runs of one condition mix modes {sorted(modes)}")
    for r in per_run:
        recorded = r["input_light_mean"]
        if recorded is not None and abs(recorded - mu) > 1e-4:
            raise InputError(r["run"], f"was made with mean light {recorded:.4f}, but the "
                                       f"schedule {schedule} has {mu:.4f}: wrong schedule?")
    summary = {}
    for key in METRICS:
        values = [r[key] for r in per_run]
        if key == "WRMSE":        # null WRMSE of a run means +inf
            values = [math.inf if v is None else v for v in values]
        summary[key] = spread(values)
    return {
        "kind": "slam_condition", "package_version": __version__,
        "gt": str(gt), "schedule": str(schedule), "mode": modes.pop(),
        "light_mean": mu, "light_mean_percent": 100.0 * mu, "power_w": power,
        "params": dict(params), "runs": per_run, "runs_failed": sum(not r["run_ok"] for r in per_run),
        "runs_unusable": sum(not r["usable"] for r in per_run), "summary": summary,
        "null_means": {"WRMSE": "+inf (no usable trajectory)", "ATE": "undefined (no usable "
                       "trajectory)", "length_ratio": "undefined (zero ground-truth length)"},
    }


def write_condition(path: str | Path, result: Mapping[str, Any]) -> None:
    write_text_atomic(path, json.dumps(_json_safe(dict(result)), indent=2, allow_nan=False) + "\n")


def read_condition(path: str | Path) -> dict[str, Any]:
    """Read a condition JSON, restoring +inf WRMSE and NaN ATE where it holds null."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not a readable condition file ({exc})") from exc
    if not isinstance(data, dict):
        raise InputError(path, f"not a condition file (a JSON {type(data).__name__}, not an "
                               f"object)")
    for run in data.get("runs", []):
        if run.get("WRMSE") is None:
            run["WRMSE"] = math.inf
        if run.get("ATE") is None:
            run["ATE"] = math.nan
    wr = data.get("summary", {}).get("WRMSE", {})
    for key in ("median", "min", "max", "q25", "q75"):
        if wr.get(key) is None and wr.get("n", 0) > 0:
            wr[key] = math.inf
    return data
