"""The one capture model: what the robot's camera records at light level k.

Every stage that looks at "frame t at level k" — the score caches, every SLAM run (tuning,
the tables, the level sweep, the replay of schedules), the policy's training tuples and its
offline replay — gets its image from :func:`capture_linear` / :func:`capture_gray8`, so
they all judge the same picture. (Before, three code paths with different noise settings
and seeds existed, and SLAM saw noise-free relit frames: a relit 0 % frame gave SLAM
1.5–2.3× the verified inliers of a real 0 % capture.)

Physics, in the sensor's linear unit (1.0 = white level = ``full_well_e`` electrons):

* A capture of radiance x has variance ``var(x) = (x·FW + r²) / FW²`` per photosite
  (shot noise plus read noise), is quantised by the ADC and clipped at white.
* A *relit* image ``I^k`` is derived from one noisy capture ``I^c`` at the recording's level
  c: with the ambient-ratio head ``I^k = I^c · (ρ + k)/(ρ + c)`` per pixel, i.e. the
  capture's noise scaled by ``s = I^k / I^c``. It already carries ``s² · var(I^c)``.
  A real capture at k would carry ``var(I^k)``: we add only the difference, never less than
  zero (when relighting *up*, the scaled noise already exceeds the sensor's; nothing can
  remove it), then quantise and clip as the sensor does.
* A noise-free radiance (the simulator's renders) passes ``source=None`` and gets the full
  variance: the simulator's own RAW captures go through here too.

Noise is drawn per photosite of the colour filter array (one sample per pixel, as the real
sensor), then the mosaic is demosaiced with the same decoder ingest uses. Each recording is
seeded by ``(seed, frame_index, level, draw)`` — a pure function of where it sits, so the
score path and the SLAM path produce bit-identical images whatever their batching. The seed
is the master seed joined with the recording's identity (:func:`recording_seed`), which
every entry point derives from the table it reads, so two sequences never share noise.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from lightning_pipe.errors import InputError
from lightning_pipe.formats.demosaic import demosaic
from lightning_pipe.imaging import linear_to_gray8
from lightning_pipe.sensor import SensorModel, mosaic

log = logging.getLogger(__name__)


def level_key(level: float) -> int:
    """A light level as an integer for seeding (per mille: 0.3 -> 300)."""
    return int(round(float(level) * 1000.0))


#: Last word of every seed of :func:`capture_rng`. The simulator's recordings are seeded by
#: the same master seed, frame and level (``sim.robot.noise_rng``, its own tag): without
#: distinct tags a frame relit to 0 % and the real 0 % recording of it drew the very same
#: noise (both level keys are 0), and every relit-against-real comparison at 0 % shared one
#: noise realisation.
RELIT_STREAM = 0x5E117


def recording_seed(seed: int, metadata: Mapping[str, Any]) -> int:
    """The capture-noise seed of one recording: the master ``seed`` joined with the SHA-256 of
    the recording it comes from (metadata ``source``, which ingest writes and the frame
    table's decomposition keeps).

    Without it, frame t at level k of every sequence drew the same noise field (a review
    measured a correlation of 0.998 between two sequences' noise), so the sequences' score
    caches and SLAM inputs were not independent draws. A table without a recorded source (a
    synthetic one) keeps the master seed. Every stage that records relit frames (the score
    caches, SLAM, the policy's tuples and replay, the feedback baseline, the sequence check)
    derives its seed here, from the same metadata: one capture model, one image.
    """
    source = metadata.get("source")
    digest = source.get("sha256") if isinstance(source, Mapping) else None
    if not isinstance(digest, str) or not digest:
        return int(seed)
    joined = hashlib.sha256(f"{int(seed)}/{digest}".encode()).hexdigest()
    return int(joined[:15], 16)  # 60 bits: a non-negative int every generator takes


def capture_rng(seed: int, frame_index: int, level: float, draw: int = 0
                ) -> np.random.Generator:
    """The generator of one recording of frame ``frame_index`` at ``level``."""
    return np.random.default_rng([int(seed), int(frame_index), level_key(level), int(draw),
                                  RELIT_STREAM])


def sensor_from_metadata(metadata: Mapping[str, Any], source: str = "") -> SensorModel:
    """The sensor a table's frames came from (metadata ``sensor``), else the default."""
    fields = metadata.get("sensor")
    if isinstance(fields, Mapping) and fields:
        try:
            return SensorModel.from_json(dict(fields))
        except (TypeError, ValueError) as exc:
            raise InputError(source or "input", f"unusable sensor metadata ({exc})") from exc
    log.warning("%s: no sensor metadata; capturing with the default SensorModel()",
                source or "input")
    return SensorModel()


def noise_variance(linear: np.ndarray, sensor: SensorModel) -> np.ndarray:
    """Per-photosite variance (linear units²) of a capture of radiance ``linear``."""
    fw = float(sensor.full_well_e)
    signal = np.clip(np.asarray(linear, dtype=np.float64), 0.0, None)
    return (signal * fw + sensor.read_noise_e ** 2) / (fw * fw)


def extra_variance(linear: np.ndarray, source: np.ndarray, sensor: SensorModel,
                   floor: float = 1e-6) -> np.ndarray:
    """Variance a capture at ``linear`` has beyond the noise its ``source`` capture carries.

    ``linear`` = s · ``source`` per photosite; the source's noise scaled by s is already in
    ``linear``. Where the source is (near) black, s is undefined: the source's read noise is
    then carried as it is (s = 1).
    """
    linear = np.clip(np.asarray(linear, dtype=np.float64), 0.0, None)
    source = np.clip(np.asarray(source, dtype=np.float64), 0.0, None)
    scale = np.where(source > floor, linear / np.maximum(source, floor), 1.0)
    carried = scale * scale * noise_variance(source, sensor)
    return np.maximum(noise_variance(linear, sensor) - carried, 0.0)


def capture_dn(linear: np.ndarray, sensor: SensorModel, rng: np.random.Generator | None,
               source: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) linear radiance -> (H, W) uint16 RAW mosaic as the sensor records it.

    ``source`` (same shape) is the capture that ``linear`` was relit from; ``None`` for a
    noise-free radiance. ``rng=None`` gives the noise-free expectation (quantised, clipped).
    """
    linear = np.asarray(linear, dtype=np.float32)
    if linear.ndim != 3 or linear.shape[-1] != 3:
        raise ValueError(f"capture needs an (H, W, 3) image, got {linear.shape}")
    if not np.isfinite(linear).all():  # the cast to DN would make NaN a silent black
        raise ValueError("capture of a radiance holding NaN or infinity")
    raw = mosaic(linear, sensor.cfa).astype(np.float64)
    if source is None:
        return sensor.to_dn(raw, rng)
    src = np.asarray(source, dtype=np.float32)
    if src.shape != linear.shape:
        raise ValueError(f"source {src.shape} and image {linear.shape} differ in shape")
    if rng is not None:
        sigma = np.sqrt(extra_variance(raw, mosaic(src, sensor.cfa), sensor))
        raw = raw + sigma * rng.standard_normal(raw.shape)
    # Noise below black is kept down to DN 0, as the ADC (and SensorModel.to_dn) keeps it:
    # clipping at black first cut half the noise of dark pixels and brightened them.
    dn = np.rint(raw * sensor.dn_range)
    return np.clip(dn + sensor.black_level, 0, sensor.white_level).astype(np.uint16)


def capture_linear(linear: np.ndarray, sensor: SensorModel, rng: np.random.Generator | None,
                   source: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) linear radiance -> (H, W, 3) float32 as captured and demosaiced."""
    return sensor.dn_to_linear(demosaic(capture_dn(linear, sensor, rng, source), sensor.cfa))


def capture_gray8(linear: np.ndarray, sensor: SensorModel, rng: np.random.Generator | None,
                  source: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) linear radiance -> (H, W) uint8 as captured, through the fixed response."""
    return linear_to_gray8(capture_linear(linear, sensor, rng, source))


def relit_capture(ambient: np.ndarray, light: np.ndarray, colour: np.ndarray, level: float,
                  capture_level: float | None, sensor: SensorModel,
                  rng: np.random.Generator | None) -> np.ndarray:
    """Frame (A, S_F) relit to ``level`` and recorded as a capture at that level.

    ``capture_level`` is the level of the recording the decomposition came from (its noise
    is carried, see the module docstring); ``None`` treats the decomposition as noise-free
    (the simulator's exact A and S).
    """
    flash = np.asarray(light, np.float32) * np.asarray(colour, np.float32)
    ambient = np.asarray(ambient, np.float32)
    image = ambient + np.float32(level) * flash
    source = None if capture_level is None else ambient + np.float32(capture_level) * flash
    return capture_linear(image, sensor, rng, source)


def decomposition_capture_level(metadata: Mapping[str, Any]) -> float | None:
    """The recording level a decomposition's noise comes from (None: noise-free).

    A decomposition of a Lee-filtered capture (CLID's ``denoise``, metadata
    ``clid_denoise_window``) carries almost none of the capture's noise where the image is
    flat; treating it as noise-free gives each level the full noise of a real capture, where
    assuming the carried noise would leave relit dark frames cleaner than real ones.
    """
    if metadata.get("noise_free") or metadata.get("clid_denoise_window"):
        return None
    value = metadata.get("capture_level")
    return None if value is None else float(value)
