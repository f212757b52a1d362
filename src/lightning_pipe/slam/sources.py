"""What a SLAM run sees: 8-bit frames, their timestamps and the camera calibration.

Frames come from (a) a decomposition table plus a schedule — frame t relit at the
schedule's level k_t and recorded through the one capture model
(:mod:`lightning_pipe.capture`: the same image the score caches judged) — or (b) a frame table as recorded (reference
recordings, online runs). Either way they reach 8 bits through the one fixed camera response
(``lightning_pipe.imaging.linear_to_gray8``); there is no auto-gain anywhere.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lightning_pipe.capture import (
    capture_rng,
    decomposition_capture_level,
    relit_capture,
    sensor_from_metadata,
)
from lightning_pipe.errors import InputError
from lightning_pipe.frames import FrameTable
from lightning_pipe.imaging import linear_to_gray8
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.schedules import read_schedule

log = logging.getLogger(__name__)

# Draw of the capture seen by each camera: the left camera's is the score caches' draw 0;
# the right camera is an independent sensor (the score caches use draws 1.. for
# re-recordings of the left image, so the right camera takes a far-away draw).
CAMERA_DRAW = {False: 0, True: 1000}

def read_schedule_levels(path: str | Path, frame_index: np.ndarray,
                         timestamps_ns: np.ndarray | None = None) -> np.ndarray:
    """Per-frame levels of a schedule (``lightning_pipe.schedules``), checked against the
    frames it drives: exactly the table's frames, in order, at the same timestamps."""
    path = Path(path)
    schedule = read_schedule(path)
    idx = schedule.frame_index
    if len(idx) != len(frame_index):
        raise InputError(path, f"schedule has {len(idx)} rows but the frames number "
                               f"{len(frame_index)}")
    if not np.array_equal(idx, frame_index):
        first = int(np.flatnonzero(idx != frame_index)[0])
        raise InputError(path, f"row {first}: frame_index {idx[first]} does not match the "
                               f"frames' {frame_index[first]}")
    if timestamps_ns is not None and not np.array_equal(schedule.timestamp_ns, timestamps_ns):
        first = int(np.flatnonzero(schedule.timestamp_ns != timestamps_ns)[0])
        raise InputError(path, f"row {first}: timestamp_ns {schedule.timestamp_ns[first]} does "
                               f"not match the frames' {timestamps_ns[first]}")
    levels = schedule.level.astype(np.float64)
    bad = (levels < 0.0) | (levels > 1.0)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise InputError(path, f"row {first}: level {levels[first]} is not in [0, 1]")
    return levels


def _check_intrinsics(path: Path, meta: dict[str, Any]) -> dict[str, float]:
    intr = meta.get("intrinsics")
    if not isinstance(intr, dict):
        raise InputError(path, "metadata lacks 'intrinsics' (fx fy cx cy)")
    out = {}
    for key in ("fx", "fy", "cx", "cy"):
        value = intr.get(key)
        if not isinstance(value, int | float) or not np.isfinite(value) or value <= 0:
            raise InputError(path, f"metadata intrinsics.{key} must be a positive number, "
                                   f"got {value!r}")
        out[key] = float(value)
    return out


@dataclass
class FrameSource:
    """A sequence of frames ready for a SLAM backend, streamed in batches."""

    path: Path
    kind: str                         # "decomposition" or "frames"
    frame_index: np.ndarray
    timestamps_ns: np.ndarray
    levels: np.ndarray                # light level in force per frame
    height: int
    width: int
    intrinsics: dict[str, float]
    baseline_m: float | None
    stereo: bool
    schedule_path: Path | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.frame_index)

    def check_timestamps(self) -> None:
        if len(self) == 0:
            raise InputError(self.path, "holds no frames")
        if np.any(np.diff(self.timestamps_ns) <= 0):
            raise InputError(self.path, "timestamps are not strictly increasing")

    def fps(self) -> int:
        """Nominal frame rate, rounded to the integer ORB-SLAM3 requires."""
        if len(self) < 2:
            return 10
        dt = float(np.median(np.diff(self.timestamps_ns))) * 1e-9
        return max(1, round(1.0 / dt))

    def iter_linear(self, right: bool = False, batch_size: int = 8, noise_seed: int | None = None
                    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield (frame_index (B,), linear images (B, H, W, 3)) as the camera recorded them.

        Relit input goes through the one capture model (:mod:`lightning_pipe.capture`):
        with ``noise_seed`` each frame is recorded exactly as the score caches and the
        policy tuples record it (same seed, frame and level give the same image); without,
        the noise-free expectation (quantised and clipped) — an ablation only.
        """
        if right and not self.stereo:
            raise InputError(self.path, "has no right-camera images (not a stereo table)")
        if self.kind == "frames":
            yield from FrameTable(self.path).iter_images(batch_size, right=right)
            return
        table = DecompositionTable(self.path)
        sensor = sensor_from_metadata(self.metadata, str(self.path))
        capture_level = decomposition_capture_level(self.metadata)
        row = 0
        for idx, ambient, light in table.iter_components(batch_size, right=right):
            images = np.empty_like(ambient)
            for i, frame in enumerate(idx):
                level = float(self.levels[row + i])
                rng = None if noise_seed is None else capture_rng(
                    noise_seed, int(frame), level, draw=CAMERA_DRAW[right])
                images[i] = relit_capture(ambient[i], light[i], table.light_colour, level,
                                          capture_level, sensor, rng)
            row += len(idx)
            yield idx, images

    def iter_gray8(self, right: bool = False, batch_size: int = 8,
                   noise_seed: int | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield (frame_index (B,), 8-bit grey images (B, H, W))."""
        for idx, images in self.iter_linear(right, batch_size, noise_seed):
            yield idx, linear_to_gray8(images)

    def render_gray8(self, path: str | Path, right: bool = False,
                     noise_seed: int | None = None) -> Path:
        """Write all frames as one (T, H, W) uint8 ``.npy`` (memory-mapped, streamed)."""
        path = Path(path)
        out = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8,
                                        shape=(len(self), self.height, self.width))
        row = 0
        side = "right" if right else "left"
        with tqdm(total=len(self), desc=f"render {side} frames", unit="frame",
                  disable=None, leave=False) as bar:
            for _, gray in self.iter_gray8(right, noise_seed=noise_seed):
                out[row:row + len(gray)] = gray
                row += len(gray)
                bar.update(len(gray))
        out.flush()
        del out
        if row != len(self):
            raise InputError(self.path, f"yielded {row} frames, expected {len(self)}")
        return path


def open_source(frames: str | Path | None = None, decomposition: str | Path | None = None,
                schedule: str | Path | None = None) -> FrameSource:
    """A frame table as recorded, or a decomposition table driven by a schedule."""
    if (frames is None) == (decomposition is None):
        raise ValueError("give either a frame table or a decomposition table (not both)")
    if frames is not None:
        if schedule is not None:
            raise ValueError("a frame table is played as recorded: it takes no schedule")
        table = FrameTable(frames)
        meta = table.metadata
        idx = table.table.column("frame_index")
        source = FrameSource(table.path, "frames", idx, table.timestamps_ns,
                             table.levels.astype(np.float64), table.height, table.width,
                             _check_intrinsics(table.path, meta), _baseline(table.path, meta),
                             table.stereo, None, meta)
    else:
        if schedule is None:
            raise ValueError("a decomposition table needs a schedule")
        assert decomposition is not None
        relit = DecompositionTable(decomposition)
        meta = relit.metadata
        idx = relit.table.column("frame_index")
        levels = read_schedule_levels(schedule, idx, relit.timestamps_ns)
        source = FrameSource(relit.path, "decomposition", idx, relit.timestamps_ns, levels,
                             relit.height, relit.width, _check_intrinsics(relit.path, meta),
                             _baseline(relit.path, meta), relit.stereo, Path(schedule), meta)
    source.check_timestamps()
    return source


def _baseline(path: Path, meta: dict[str, Any]) -> float | None:
    value = meta.get("baseline_m")
    if value is None or value == 0:   # mono recordings carry no (or a zero) baseline
        return None
    if not isinstance(value, int | float) or not np.isfinite(value) or value <= 0:
        raise InputError(path, f"metadata baseline_m must be a positive number, got {value!r}")
    return float(value)
