"""Light schedules: one level per frame of a sequence, and the simple schedules to compare with.

A schedule file (``results/schedules/{seq}/{sched}.parquet``, ``docs/formats.md``) holds
``frame_index``, ``timestamp_ns``, ``level``, ``level_index`` and optional per-frame float
columns (the oracle's energy terms); metadata ``lightning_pipe`` JSON has ``kind =
schedule``, ``name``, ``levels`` (the candidate set the indices refer to), ``parameters``.

Baselines: constant schedules (``const000`` … ``const100``) and a brightness-feedback
controller — what an auto-exposure-minded engineer would build: an incremental PI
controller on the mean 8-bit brightness of the frame the camera actually sees (the relit
frame at the level in force, recorded with the sensor's noise), updated every
``period_frames`` frames toward a target grey, its command quantised to the K levels.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.relight import DecompositionTable, relight
from lightning_pipe.store import TensorTableReader, TensorTableWriter
from lightning_pipe.workflow_support import level_tag

SCHEDULE_KIND = "schedule"
REQUIRED_COLUMNS = ("frame_index", "timestamp_ns", "level", "level_index")
_CONSTANT = re.compile(r"^const(\d{3})$")


@dataclass
class Schedule:
    """A level index per frame; ``levels`` is the candidate set the indices refer to."""

    name: str
    frame_index: np.ndarray
    timestamp_ns: np.ndarray
    level_index: np.ndarray
    levels: np.ndarray
    terms: dict[str, np.ndarray] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.frame_index = np.asarray(self.frame_index, np.int32)
        self.timestamp_ns = np.asarray(self.timestamp_ns, np.int64)
        self.level_index = np.asarray(self.level_index, np.int32)
        self.levels = np.asarray(self.levels, np.float32)
        n = len(self.frame_index)
        if len(self.timestamp_ns) != n or len(self.level_index) != n:
            raise ValueError(f"schedule {self.name}: columns of different lengths")
        if n and (self.level_index.min() < 0 or self.level_index.max() >= len(self.levels)):
            raise ValueError(f"schedule {self.name}: level indices outside 0..{len(self.levels) - 1}")
        for key, values in self.terms.items():
            if len(values) != n:
                raise ValueError(f"schedule {self.name}: term {key} has {len(values)} rows, not {n}")

    def __len__(self) -> int:
        return len(self.frame_index)

    @property
    def level(self) -> np.ndarray:
        return self.levels[self.level_index]

    @property
    def metadata(self) -> dict[str, Any]:
        """The file's ``lightning_pipe`` metadata (as other stages' readers expose it)."""
        return {"kind": SCHEDULE_KIND, "name": self.name,
                "levels": [float(v) for v in self.levels], "parameters": self.parameters}


def write_schedule(path: str | Path, schedule: Schedule) -> Path:
    """Write atomically (plain Parquet columns + ``lightning_pipe`` metadata)."""
    scalars = {"frame_index": "int32", "timestamp_ns": "int64", "level": "float32",
               "level_index": "int32", **{k: "float64" for k in schedule.terms}}
    meta = {"name": schedule.name, "levels": [float(v) for v in schedule.levels],
            "parameters": schedule.parameters}
    level = schedule.level
    with TensorTableWriter(path, SCHEDULE_KIND, [], scalars, meta,
                           rows_per_group=max(1, min(len(schedule), 65536))) as writer:
        for i in range(len(schedule)):
            writer.append(frame_index=int(schedule.frame_index[i]),
                          timestamp_ns=int(schedule.timestamp_ns[i]), level=float(level[i]),
                          level_index=int(schedule.level_index[i]),
                          **{k: float(v[i]) for k, v in schedule.terms.items()})
    return Path(path)


def read_schedule(path: str | Path, levels: Sequence[float] | None = None) -> Schedule:
    """Read and check a schedule; with ``levels``, also that it refers to that candidate set."""
    import pyarrow.parquet as pq

    reader = TensorTableReader(path, kind=SCHEDULE_KIND)
    names = pq.read_schema(reader.path).names
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise InputError(reader.path, f"schedule lacks columns {missing}")
    meta = reader.metadata
    cols = {c: reader.column(c) for c in REQUIRED_COLUMNS}
    if len(cols["frame_index"]) == 0:
        raise InputError(reader.path, "schedule is empty")
    stored = meta.get("levels")
    if levels is None and stored is None:
        raise InputError(reader.path, "metadata has no 'levels' and none were given")
    lv = np.asarray(levels if levels is not None else stored, np.float32)
    if levels is not None and stored is not None and (
            len(stored) != len(lv) or not np.allclose(stored, lv, atol=1e-6)):
        raise InputError(reader.path, f"schedule refers to levels {stored}, expected {lv.tolist()}")
    idx = cols["level_index"].astype(np.int64)
    level = cols["level"].astype(np.float32)
    if not np.all(np.isfinite(level)):
        raise InputError(reader.path, "level holds NaN or infinite values")
    bad = (idx < 0) | (idx >= len(lv))
    if bad.any():
        raise InputError(reader.path, f"level_index {int(idx[bad][0])} is outside 0..{len(lv) - 1}")
    off = np.abs(lv[idx] - level) > 1e-4
    if off.any():
        i = int(np.argmax(off))
        raise InputError(reader.path, f"row {i}: level {level[i]} is not level #{idx[i]} = {lv[idx[i]]}")
    frames = cols["frame_index"]
    if np.any(np.diff(frames.astype(np.int64)) <= 0):
        raise InputError(reader.path, "frame_index is not strictly increasing")
    terms = {c: reader.column(c).astype(np.float64) for c in names if c not in REQUIRED_COLUMNS}
    return Schedule(str(meta.get("name", Path(path).stem)), frames, cols["timestamp_ns"], idx, lv,
                    terms, dict(meta.get("parameters") or {}))


def constant_name(level: float) -> str:
    """``constant_name(0.5) == 'const050'``."""
    return level_tag("const", level)


def constant_level(name: str) -> float:
    """``constant_level('const050') == 0.5``."""
    match = _CONSTANT.match(name)
    if not match or int(match.group(1)) > 100:
        raise ConfigError("schedule", f"'{name}' is not a constant schedule name (const000..const100)")
    return int(match.group(1)) / 100.0


def level_index_of(level: float, levels: np.ndarray, key: str = "level") -> int:
    """Index of ``level`` in ``levels``; a level that is not a candidate is a config error."""
    levels = np.asarray(levels, np.float64)
    i = int(np.argmin(np.abs(levels - level)))
    if abs(levels[i] - level) > 1e-6:
        raise ConfigError(key, f"{level} is not one of the levels {levels.tolist()}")
    return i


def constant_schedule(level: float, levels: np.ndarray, frame_index: np.ndarray,
                      timestamp_ns: np.ndarray) -> Schedule:
    i = level_index_of(level, levels)
    return Schedule(constant_name(level), frame_index, timestamp_ns,
                    np.full(len(frame_index), i, np.int32), levels, parameters={"level": float(level)})


@dataclass(frozen=True)
class FeedbackParams:
    """Incremental PI on mean 8-bit brightness (0..1); gains are per update."""

    target: float = 0.45
    kp: float = 0.5
    ki: float = 1.0
    period_frames: int = 10
    initial_level: float = 0.5
    deadband: float = 0.02

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, key: str = "feedback") -> FeedbackParams:
        from lightning_pipe.scores.params import Params

        p = Params(data, key)
        p.check_known(set(cls.__dataclass_fields__))
        return cls(target=p.number("target", cls.target, minimum=0, maximum=1, strict_min=True),
                   kp=p.number("kp", cls.kp, minimum=0),
                   ki=p.number("ki", cls.ki, minimum=0),
                   period_frames=p.integer("period_frames", cls.period_frames, minimum=1),
                   initial_level=p.number("initial_level", cls.initial_level, minimum=0, maximum=1),
                   deadband=p.number("deadband", cls.deadband, minimum=0, maximum=1))

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


class BrightnessFeedback:
    """The controller: ``observe(brightness)`` at update frames, ``level_index`` in force."""

    def __init__(self, levels: np.ndarray, params: FeedbackParams):
        self.levels = np.asarray(levels, np.float64)
        self.p = params
        self.command = float(np.clip(params.initial_level, self.levels[0], self.levels[-1]))
        self._previous_error: float | None = None

    @property
    def level_index(self) -> int:
        return int(np.argmin(np.abs(self.levels - self.command)))

    def observe(self, brightness: float) -> None:
        """Velocity-form PI (no integrator wind-up: the command itself is clamped)."""
        error = self.p.target - float(brightness)
        if abs(error) < self.p.deadband:
            error = 0.0
        change = self.p.ki * error
        if self._previous_error is not None:
            change += self.p.kp * (error - self._previous_error)
        self._previous_error = error
        self.command = float(np.clip(self.command + change, self.levels[0], self.levels[-1]))


def run_feedback(measure: Callable[[int, int], float], n_frames: int, levels: np.ndarray,
                 params: FeedbackParams) -> np.ndarray:
    """Level index per frame; ``measure(row, level_index)`` is the brightness the camera sees.

    The level decided after seeing frame t applies from frame t+1 (causal).
    """
    controller = BrightnessFeedback(levels, params)
    out = np.empty(n_frames, np.int32)
    for t in range(n_frames):
        out[t] = controller.level_index
        if t % params.period_frames == 0:
            controller.observe(measure(t, int(out[t])))
    return out


def feedback_schedule(table: DecompositionTable, levels: np.ndarray, params: FeedbackParams,
                      seed: int, batch_frames: int = 8) -> Schedule:
    """Run the controller on a decomposition table, streaming frames in order; the camera
    sees each frame relit at the level in force and recorded like the scores' captures."""
    from lightning_pipe.capture import (
        capture_gray8,
        capture_rng,
        decomposition_capture_level,
        sensor_from_metadata,
    )

    sensor = sensor_from_metadata(table.metadata, str(table.path))
    capture_level = decomposition_capture_level(table.metadata)
    levels = np.asarray(levels, np.float32)
    frames = table.table.column("frame_index")
    batches = table.iter_components(batch_frames)
    cache: dict[str, Any] = {"row": 0, "batch": None, "base": 0}

    def measure(row: int, level_index: int) -> float:
        # Frames are asked for in increasing order: advance the stream to ``row``.
        while cache["batch"] is None or row >= cache["base"] + len(cache["batch"][0]):
            if cache["batch"] is not None:
                cache["base"] += len(cache["batch"][0])
            cache["batch"] = next(batches)
        _, ambient, light = cache["batch"]
        j = row - cache["base"]
        level = float(levels[level_index])
        image = relight(ambient[j], light[j], table.light_colour, level, clip=False)
        if not np.all(np.isfinite(image)):
            raise InputError(table.path, f"frame {frames[row]}: non-finite values")
        source = None if capture_level is None else relight(
            ambient[j], light[j], table.light_colour, capture_level, clip=False)
        gray = capture_gray8(image, sensor, capture_rng(seed, int(frames[row]), level), source)
        return float(gray.mean()) / 255.0

    indices = run_feedback(measure, len(table), levels, params)
    return Schedule("feedback", frames, table.timestamps_ns, indices, levels,
                    parameters={**params.to_json(), "seed": int(seed)})
