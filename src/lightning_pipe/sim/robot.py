"""The virtual robot: a scenario's path, a stereo camera, an onboard LED and a RAW sensor.

``VirtualRobot.step(level)`` renders the next pose with the commanded light level and
returns what the robot would record (Bayer mosaics) together with the linear image as
ingest decodes it, so a controller can be run in closed loop. Rendering (A, S) happens once
per pose (cached); sampling the sensor at any level is a multiply-add plus noise.

Noise is seeded per (noise seed, frame index, level), so a frame's noise does not depend
on the order in which levels were commanded before it.
"""

from __future__ import annotations

import functools
import zlib
from dataclasses import dataclass

import numpy as np

from lightning_pipe import capture
from lightning_pipe.formats.demosaic import decode_linear
from lightning_pipe.formats.encodings import bayer_encoding, lookup
from lightning_pipe.formats.rosbag import PinholeCalibration
from lightning_pipe.sensor import SensorModel
from lightning_pipe.sim.raycast import PinholeCamera
from lightning_pipe.sim.render import (
    EXPOSURE_PER_NIT,
    OnboardLight,
    Renderer,
    StereoRig,
    render_views,
)
from lightning_pipe.sim.scenarios import Scenario, build_scenario

View = tuple[np.ndarray, np.ndarray]  # (A, S), each (H, W, 3) float32 linear


def capture_dn(ambient: np.ndarray, light: np.ndarray, level: float, sensor: SensorModel,
               rng: np.random.Generator | None) -> np.ndarray:
    """The (H, W) uint16 Bayer mosaic the sensor records of A + level * S.

    ``rng=None`` gives the noise-free expectation (still quantised and clipped). This is
    the one capture model (:mod:`lightning_pipe.capture`) for a noise-free radiance.
    """
    if not 0.0 <= level <= 1.0:
        raise ValueError(f"light level {level} outside [0, 1]")
    return capture.capture_dn(ambient + np.float32(level) * light, sensor, rng)


def decode(dn: np.ndarray, sensor: SensorModel) -> np.ndarray:
    """Mosaic -> linear RGB exactly as ingest decodes a recorded frame."""
    encoding = lookup(bayer_encoding(sensor.cfa, 16))
    assert encoding is not None  # every CFA has a 16-bit Bayer encoding
    return decode_linear(dn, encoding, sensor.black_level, sensor.white_level)


#: Last word of every seed of :func:`noise_rng`, apart from the capture model's
#: (:data:`lightning_pipe.capture.RELIT_STREAM`): a recording and a relit frame never
#: share noise.
RECORDING_STREAM = 0x5EC0


def noise_rng(noise_seed: int, frame_index: int, level: float, camera: int = 0
              ) -> np.random.Generator:
    """Independent noise stream per (seed, frame, level, camera)."""
    return np.random.default_rng([int(noise_seed), int(frame_index),
                                  int(round(level * 1_000_000)), int(camera),
                                  RECORDING_STREAM])


@dataclass(frozen=True)
class Frame:
    """One synchronised stereo frame as recorded at ``level``, with ground truth."""

    index: int
    stamp_ns: int
    pose: np.ndarray            # (7,) tx ty tz qx qy qz qw, cam0-to-world
    level: float
    image: np.ndarray           # (H, W, 3) float32 linear, demosaiced like ingest
    mosaic: np.ndarray          # (H, W) uint16 Bayer DN
    ambient: np.ndarray         # (H, W, 3) noise-free A
    light: np.ndarray           # (H, W, 3) noise-free S per unit level
    image_right: np.ndarray | None = None
    mosaic_right: np.ndarray | None = None
    ambient_right: np.ndarray | None = None
    light_right: np.ndarray | None = None


class VirtualRobot:
    """A robot walking a scenario's path; ``step(level)`` records the next frame.

    ``scenario`` is a registry name or a built Scenario; ``seed`` selects the scenario
    variant (scene and path), ``noise_seed`` the sensor noise (default: the scenario's name
    and variant, so that two scenarios recorded with the same seed never share noise: on the
    seed alone, frame t at level k of any two drew one noise field, a correlation of 0.97);
    ``noise=False`` records noise-free (but quantised and clipped) frames.
    """

    def __init__(self, scenario: str | Scenario, seed: int = 0, *, width: int = 320,
                 height: int = 240, focal_px: float | None = None, stereo: bool = True,
                 baseline_m: float = 0.12, sensor: SensorModel | None = None,
                 light: OnboardLight | None = None, exposure: float = EXPOSURE_PER_NIT,
                 noise: bool = True, noise_seed: int | None = None):
        if width % 2 or height % 2 or width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive and even (Bayer), got {width}x{height}")
        self.scenario = (scenario if isinstance(scenario, Scenario)
                         else build_scenario(scenario, seed))
        self.camera = (PinholeCamera.scaled(width, height) if focal_px is None
                       else PinholeCamera(width, height, focal_px, focal_px))
        self.stereo = stereo
        self.rig = StereoRig(baseline_m)
        self.sensor = sensor or SensorModel()
        self.renderer = Renderer(self.scenario.scene, self.camera, light, exposure)
        self.trajectory = self.scenario.trajectory()
        self.noise = noise
        self.noise_seed = (zlib.crc32(f"{self.scenario.name}/noise/{self.scenario.seed}".encode())
                           if noise_seed is None else int(noise_seed))
        self._next = 0
        self.views = functools.lru_cache(maxsize=2)(self._render)

    # ------------------------------------------------------------------ state
    def __len__(self) -> int:
        return len(self.trajectory)

    @property
    def done(self) -> bool:
        return self._next >= len(self)

    @property
    def index(self) -> int:
        """Index of the frame the next ``step`` records."""
        return self._next

    def reset(self) -> None:
        self._next = 0

    @property
    def calibration(self) -> PinholeCalibration:
        cam = self.camera
        cx, cy = cam.principal_point
        return PinholeCalibration(cam.width, cam.height, cam.fx, cam.fy, cx, cy,
                                  self.rig.baseline_m if self.stereo else 0.0)

    # ------------------------------------------------------------------ rendering
    def _render(self, index: int) -> tuple[View, ...]:
        """(A, S) of the left camera (and the right one) at pose ``index``."""
        return tuple(render_views(self.renderer, self.trajectory.matrices[index],
                                  self.stereo, self.rig))

    def frame(self, index: int, level: float) -> Frame:
        """Record pose ``index`` at ``level`` (does not move the robot)."""
        if not 0 <= index < len(self):
            raise IndexError(f"frame {index} outside 0..{len(self) - 1}")
        level = float(level)
        if not (np.isfinite(level) and 0.0 <= level <= 1.0):
            raise ValueError(f"light level {level} outside [0, 1]")
        views = self.views(index)
        recorded = []
        for cam, (ambient, light) in enumerate(views):
            rng = noise_rng(self.noise_seed, index, level, cam) if self.noise else None
            dn = capture_dn(ambient, light, level, self.sensor, rng)
            recorded.append((dn, decode(dn, self.sensor), ambient, light))
        right = recorded[1] if self.stereo else (None, None, None, None)
        dn, image, ambient, light = recorded[0]
        return Frame(index, int(self.trajectory.stamps_ns[index]),
                     self.trajectory.pose7[index].copy(), level, image, dn, ambient, light,
                     image_right=right[1], mosaic_right=right[0], ambient_right=right[2],
                     light_right=right[3])

    def step(self, level: float) -> Frame:
        """Record the next pose at the commanded ``level`` and advance."""
        if self.done:
            raise StopIteration("the robot has reached the end of its path; call reset()")
        out = self.frame(self._next, level)
        self._next += 1
        return out
