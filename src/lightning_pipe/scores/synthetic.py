"""Small synthetic decomposition tables (a textured wall panning past the camera) for the
tests and benchmarks of the scores and oracle stages — no simulator needed, sizes tiny.

The wall's reflectance is multi-scale noise plus random rectangles; ambient light is dim
(``ambient`` may vary per frame), the onboard light falls off from the image centre and an
optional ``specular`` patch (a reflective surface) saturates the sensor at high levels.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lightning_pipe.relight import decomposition_writer
from lightning_pipe.sensor import SensorModel


def wall_texture(height: int, width: int, seed: int) -> np.ndarray:
    """(H, W) reflectance in [0.05, 0.95] with corners at many scales."""
    import cv2

    rng = np.random.default_rng(seed)
    tex = np.zeros((height, width), np.float32)
    for scale, weight in ((16, 0.5), (6, 0.3), (3, 0.2)):
        coarse = rng.random((max(2, height // scale), max(2, width // scale))).astype(np.float32)
        tex += weight * cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
    for _ in range(max(4, height * width // 1500)):
        x, y = int(rng.integers(0, width)), int(rng.integers(0, height))
        s = int(rng.integers(3, max(4, min(height, width) // 6)))
        cv2.rectangle(tex, (x, y), (x + s, y + s), float(rng.random()), -1)
    return np.clip(tex, 0.05, 0.95)


def write_synthetic_decomposition(path: str | Path, frames: int = 6, height: int = 24,
                                  width: int = 32, seed: int = 0, shift: int = 2,
                                  ambient: float | Sequence[float] = 0.02,
                                  light_gain: float = 0.8,
                                  specular: tuple[int, int, int, int] | None = None,
                                  specular_gain: float = 4.0,
                                  light_colour: Sequence[float] = (1.0, 0.95, 0.9),
                                  sensor: SensorModel | None = None) -> Path:
    """Write a decomposition table of ``frames`` frames; the camera pans ``shift`` px/frame.

    ``specular`` = (x0, y0, x1, y1) pixel box of the image where the light map is multiplied
    by ``specular_gain`` (fixed in the image, like a reflection that follows the light).
    """
    path = Path(path)
    ambient_t = np.broadcast_to(np.asarray(ambient, np.float32), (frames,))
    tex = wall_texture(height, width + shift * frames, seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    r2 = ((xx - width / 2) / width) ** 2 + ((yy - height / 2) / height) ** 2
    falloff = (light_gain / (1.0 + 4.0 * r2)).astype(np.float32)
    if specular is not None:
        x0, y0, x1, y1 = specular
        falloff[y0:y1, x0:x1] *= specular_gain
    sensor = sensor or SensorModel()
    meta = {"light_colour": [float(c) for c in light_colour], "sensor": sensor.to_json(),
            "capture_level": 0.5, "model_sha256": "synthetic",
            "intrinsics": {"fx": 0.9 * width, "fy": 0.9 * width, "cx": width / 2, "cy": height / 2}}
    with decomposition_writer(path, height, width, meta) as writer:
        for t in range(frames):
            refl = tex[:, t * shift:t * shift + width]
            amb = (refl * ambient_t[t])[..., None] * np.ones(3, np.float32)
            light = (refl * falloff)[..., None]
            writer.append(frame_index=t, timestamp_ns=t * 100_000_000, ambient=amb, light=light)
    return path
