"""Relit candidate images as the sensor would have recorded them.

A relit image ``I^k`` is a noise-free estimate of radiance; a real capture at level k adds
shot and read noise, quantises, clips at the white level and is demosaiced. Scorers and
matchers must see that capture, otherwise a dark frame looks as good as a lit one (no
noise) and blown highlights look fine (no clipping). We sample the relit RGB image through
the colour filter array, record the mosaic with :class:`~lightning_pipe.sensor.SensorModel`
(one noise sample per photosite, as the real sensor; three times cheaper than recording
RGB), demosaic it with ingest's decoding path and convert with the one fixed response
(:func:`lightning_pipe.imaging.linear_to_gray8`).

Each recording is seeded by ``(seed, frame_index, level_index, draw)`` so a cache is the
same whichever chunking computed it; ``draw`` 0 is "the" capture used by every scorer and
matcher, further draws are independent re-recordings of the same radiance (the noise
resample a repeatability measure needs).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from lightning_pipe.formats.demosaic import demosaic
from lightning_pipe.imaging import linear_to_gray8
from lightning_pipe.sensor import SensorModel, mosaic

log = logging.getLogger(__name__)


def sensor_from_metadata(metadata: Mapping[str, Any], source: str = "") -> SensorModel:
    """The sensor a decomposition's frames came from (metadata ``sensor``), else the default."""
    fields = metadata.get("sensor")
    if isinstance(fields, Mapping) and fields:
        return SensorModel.from_json(dict(fields))
    log.warning("%s: no sensor metadata; scoring with the default SensorModel()", source or "input")
    return SensorModel()


def capture_rng(seed: int, frame_index: int, level_index: int, draw: int) -> np.random.Generator:
    """The generator of one recording: a pure function of where it sits in the sequence."""
    return np.random.default_rng([int(seed), int(frame_index), int(level_index), int(draw)])


def record_linear(linear: np.ndarray, sensor: SensorModel, rng: np.random.Generator | None
                  ) -> np.ndarray:
    """(H, W, 3) linear radiance -> (H, W, 3) float32 as captured: CFA, noise, ADC, demosaic."""
    raw = sensor.to_dn(mosaic(np.asarray(linear, dtype=np.float32), sensor.cfa), rng)
    return sensor.dn_to_linear(demosaic(raw, sensor.cfa))


def record_gray8(linear: np.ndarray, sensor: SensorModel, rng: np.random.Generator | None
                 ) -> np.ndarray:
    """(H, W, 3) linear radiance -> (H, W) uint8 as captured, through the fixed response."""
    return linear_to_gray8(record_linear(linear, sensor, rng))


class Capture:
    """One candidate image (frame t at level k) and its recordings, each made at most once."""

    __slots__ = ("linear", "sensor", "seed", "frame_index", "level_index", "_draws")

    def __init__(self, linear: np.ndarray, sensor: SensorModel, seed: int, frame_index: int,
                 level_index: int):
        self.linear = linear
        self.sensor = sensor
        self.seed = int(seed)
        self.frame_index = int(frame_index)
        self.level_index = int(level_index)
        self._draws: dict[int, np.ndarray] = {}

    def rng(self, draw: int) -> np.random.Generator:
        return capture_rng(self.seed, self.frame_index, self.level_index, draw)

    def gray8(self, draw: int = 0) -> np.ndarray:
        """The ``draw``-th independent recording as an 8-bit grey image (cached)."""
        if draw not in self._draws:
            self._draws[draw] = record_gray8(self.linear, self.sensor, self.rng(draw))
        return self._draws[draw]

    def recorded_linear(self, draw: int = 0) -> np.ndarray:
        """The same recording as linear RGB (recomputed: only learned scorers want colour)."""
        return record_linear(self.linear, self.sensor, self.rng(draw))


def frame_captures(images: np.ndarray, sensor: SensorModel, seed: int, frame_index: int
                   ) -> list[Capture]:
    """The K candidate captures of one frame from its relit images (K, H, W, 3)."""
    return [Capture(images[k], sensor, seed, frame_index, k) for k in range(images.shape[0])]
