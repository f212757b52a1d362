"""Candidate images of the score caches: frame t at each level k, as the camera records it.

The recording itself is the one capture model, :mod:`lightning_pipe.capture` (carried noise
of the relit capture, the extra shot/read noise a capture at k has, ADC, clipping, CFA and
demosaic); this module only holds the K candidates of a frame and their recordings, each
made at most once. ``draw`` 0 is "the" capture every scorer, matcher, SLAM run and policy
tuple sees (seeded by ``(seed, frame_index, level, 0)``); further draws are independent
re-recordings of the same radiance (the noise resample a repeatability measure needs).
"""

from __future__ import annotations

import numpy as np

from lightning_pipe.capture import capture_gray8, capture_linear, capture_rng
from lightning_pipe.sensor import SensorModel


class Capture:
    """One candidate image (frame t at level k) and its recordings, each made at most once.

    ``linear`` is the unclipped radiance estimate at ``level``; ``source`` the capture it was
    relit from (``None`` for a noise-free radiance).
    """

    __slots__ = ("linear", "source", "sensor", "seed", "frame_index", "level", "_draws")

    def __init__(self, linear: np.ndarray, sensor: SensorModel, seed: int, frame_index: int,
                 level: float, source: np.ndarray | None = None):
        self.linear = linear
        self.source = source
        self.sensor = sensor
        self.seed = int(seed)
        self.frame_index = int(frame_index)
        self.level = float(level)
        self._draws: dict[int, np.ndarray] = {}

    def rng(self, draw: int) -> np.random.Generator:
        return capture_rng(self.seed, self.frame_index, self.level, draw)

    def gray8(self, draw: int = 0) -> np.ndarray:
        """The ``draw``-th independent recording as an 8-bit grey image (cached)."""
        if draw not in self._draws:
            self._draws[draw] = capture_gray8(self.linear, self.sensor, self.rng(draw),
                                              self.source)
        return self._draws[draw]

    def recorded_linear(self, draw: int = 0) -> np.ndarray:
        """The same recording as linear RGB (recomputed: only learned scorers want colour)."""
        return capture_linear(self.linear, self.sensor, self.rng(draw), self.source)


def frame_captures(images: np.ndarray, sensor: SensorModel, seed: int, frame_index: int,
                   levels: np.ndarray, source: np.ndarray | None = None) -> list[Capture]:
    """The K candidate captures of one frame from its unclipped relit images (K, H, W, 3)."""
    return [Capture(images[i], sensor, seed, frame_index, float(levels[i]), source)
            for i in range(images.shape[0])]
