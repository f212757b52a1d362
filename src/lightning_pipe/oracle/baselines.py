"""The oracle's baselines: what the optimal schedule is compared with.

Constant schedules (``const000`` … ``const100``) and a brightness-feedback controller —
what an auto-exposure-minded engineer would build: an incremental PI controller on the mean
8-bit brightness of the frame the camera actually sees (the relit frame at the level in
force, recorded with the sensor's noise), updated every ``period_frames`` frames toward a
target grey, its command quantised to the K levels.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lightning_pipe.errors import InputError
from lightning_pipe.levels import constant_name, level_index_of
from lightning_pipe.params import Params, defaults
from lightning_pipe.relight import DecompositionTable, relight
from lightning_pipe.schedules import Schedule


def constant_schedule(level: float, levels: np.ndarray, frame_index: np.ndarray,
                      timestamp_ns: np.ndarray) -> Schedule:
    i = level_index_of(level, levels)
    return Schedule(constant_name(level), frame_index, timestamp_ns,
                    np.full(len(frame_index), i, np.int32), levels, parameters={"level": float(level)})


_FEEDBACK = defaults("oracle.feedback")  # the schema holds the defaults, written nowhere else


@dataclass(frozen=True)
class FeedbackParams:
    """Incremental PI on mean 8-bit brightness (0..1); gains are per update."""

    target: float = _FEEDBACK["target"]
    kp: float = _FEEDBACK["kp"]
    ki: float = _FEEDBACK["ki"]
    period_frames: int = _FEEDBACK["period_frames"]
    initial_level: float = _FEEDBACK["initial_level"]
    deadband: float = _FEEDBACK["deadband"]

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, key: str = "feedback") -> FeedbackParams:
        p = Params.from_schema("oracle.feedback", data, key, known=cls.__dataclass_fields__)
        return cls(target=p.number("target", minimum=0, maximum=1, strict_min=True),
                   kp=p.number("kp", minimum=0),
                   ki=p.number("ki", minimum=0),
                   period_frames=p.integer("period_frames", minimum=1),
                   initial_level=p.number("initial_level", minimum=0, maximum=1),
                   deadband=p.number("deadband", minimum=0, maximum=1))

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
        recording_seed,
        sensor_from_metadata,
    )

    sensor = sensor_from_metadata(table.metadata, str(table.path))
    capture_level = decomposition_capture_level(table.metadata)
    noise_seed = recording_seed(seed, table.metadata)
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
        gray = capture_gray8(image, sensor, capture_rng(noise_seed, int(frames[row]), level), source)
        return float(gray.mean()) / 255.0

    indices = run_feedback(measure, len(table), levels, params)
    return Schedule("feedback", frames, table.timestamps_ns, indices, levels,
                    parameters={**params.to_json(), "seed": int(seed)})
