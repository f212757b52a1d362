"""Rollouts of the policy: offline replay on a recorded sequence, and the hold logic they share.

The policy decides every ``decision_interval`` frames and the light holds each command; a
command decided on frame t reaches the light ``actuation_delay`` frames later (1: the next
frame; the decided-on frame was already exposed). Each frame is recorded with the level in
force while it was exposed. Offline, the frame a decision sees is the CLID decomposition
relit at the level in force (clipped, with the sensor's noise when ``sensor_noise``),
exactly as the training tuples were made.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lightning_pipe.capture import (
    decomposition_capture_level,
    recording_seed,
    sensor_from_metadata,
)
from lightning_pipe.errors import InputError
from lightning_pipe.policy.data import as_captured, hold_for_recording
from lightning_pipe.policy.params import PolicyParams
from lightning_pipe.policy.preprocess import ImageProblem
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.schedules import Schedule, write_schedule

log = logging.getLogger(__name__)

class HeldCommand:
    """The light level in force per frame, given commands that are decided and then held."""

    def __init__(self, initial_index: int, interval: int, delay: int):
        if interval < 1 or not 1 <= delay <= interval:
            raise ValueError(f"need interval >= 1 and 1 <= delay <= interval, got {interval}, {delay}")
        self.interval = interval
        self.delay = delay
        self.in_force = int(initial_index)
        self._pending: tuple[int, int] | None = None  # (frame it takes effect, level index)
        self.decision_frames: list[int] = []

    def level_at(self, frame: int) -> int:
        """Index of the level exposing ``frame`` (call once per frame, in order)."""
        if self._pending is not None and frame >= self._pending[0]:
            self.in_force = self._pending[1]
            self._pending = None
        return self.in_force

    def is_decision(self, frame: int) -> bool:
        return frame % self.interval == 0

    def command(self, frame: int, level_index: int) -> None:
        """A decision made on ``frame``; it takes effect ``delay`` frames later."""
        self.decision_frames.append(frame)
        self._pending = (frame + self.delay, int(level_index))


def run_hold_loop(num_frames: int, decide: Callable[[int, int], int], params: PolicyParams
                  ) -> tuple[np.ndarray, list[int]]:
    """Per-frame level indices of a held-command rollout.

    ``decide(frame, level_index_in_force) -> level_index`` is called on decision frames.
    """
    hold = HeldCommand(params.level_index(params.initial_level), params.decision_interval,
                       params.actuation_delay)
    out = np.empty(num_frames, dtype=np.int32)
    for t in range(num_frames):
        out[t] = hold.level_at(t)
        if hold.is_decision(t):
            hold.command(t, decide(t, int(out[t])))
    return out, hold.decision_frames


def replay_offline(decomposition: str | Path, decide_image: Callable[[np.ndarray, float], int],
                   params: PolicyParams, output: str | Path, name: str = "ilc",
                   extra_metadata: dict[str, Any] | None = None, batch_size: int = 8,
                   frame_rate_hz: float | None = None) -> np.ndarray:
    """Replay the policy on a recorded sequence's decomposition; write its schedule Parquet.

    ``decide_image(linear_image (H, W, 3), level_in_force) -> level_index``. Frames are
    streamed in order; only decision frames are relit. With ``frame_rate_hz`` (the rate
    ``params.decision_interval`` is for) the policy decides at the same control rate on a
    recording at another frame rate (:func:`~lightning_pipe.policy.data.hold_for_recording`).
    """
    table = DecompositionTable(decomposition)
    sensor = sensor_from_metadata(table.metadata, str(table.path))
    capture_level = decomposition_capture_level(table.metadata)
    noise_seed = recording_seed(params.seed, table.metadata)
    levels = np.asarray(params.levels, dtype=np.float32)
    frames = table.table.column("frame_index").astype(np.int64)
    stamps = table.timestamps_ns.astype(np.int64)
    if len(frames) == 0:
        raise InputError(table.path, "decomposition has no frames")
    hold = hold_for_recording(table.path, stamps, frame_rate_hz, params.decision_interval)
    if hold != params.decision_interval:
        log.info("%s: %d frames per decision (the %d of %g Hz data, at this recording's rate)",
                 table.path.name, hold, params.decision_interval, frame_rate_hz)
        params = replace(params, decision_interval=hold,
                         actuation_delay=min(params.actuation_delay, hold))
    components = table.iter_components(batch_size)
    buffer: dict[str, Any] = {"start": 0, "stop": 0}

    def frame_components(t: int) -> tuple[np.ndarray, np.ndarray]:
        while t >= buffer["stop"]:
            idx, ambient, light = next(components)
            buffer.update(start=buffer["stop"], stop=buffer["stop"] + len(idx), ambient=ambient,
                          light=light)
        j = t - buffer["start"]
        return buffer["ambient"][j], buffer["light"][j]

    bar = tqdm(total=len(frames), desc=f"replay {table.path.stem}", unit="frame", leave=False)

    def decide(t: int, in_force: int) -> int:
        ambient, light = frame_components(t)
        image = as_captured(ambient, light, table.light_colour, float(levels[in_force]),
                            capture_level, sensor, noise_seed, int(frames[t]),
                            params.sensor_noise)
        try:
            choice = decide_image(image, float(levels[in_force]))
        except ImageProblem as exc:
            raise InputError(table.path, f"frame {frames[t]}: {exc}") from exc
        bar.update(params.decision_interval)
        return choice

    with bar:
        schedule, decisions = run_hold_loop(len(frames), decide, params)
    write_schedule(output, Schedule(name, frames, stamps, schedule, levels, parameters={
        "decision_interval": params.decision_interval,
        "actuation_delay": params.actuation_delay, "initial_level": params.initial_level,
        "sensor_noise": params.sensor_noise, "seed": params.seed,
        "decision_frames": decisions, "decomposition": str(decomposition),
        **(extra_metadata or {}),
    }))
    log.info("%s: %d frames, %d decisions, mean level %.3f", table.path.name, len(frames),
             len(decisions), float(levels[schedule].mean()))
    return schedule
