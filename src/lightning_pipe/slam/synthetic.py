"""A small ray-cast textured corridor with known camera poses.

SLAM backends and metrics need image sequences whose true trajectory is known, at sizes a
unit test can afford; a box corridor with multi-scale noise texture is 3-D (monocular
initialisation works), has corners everywhere (ORB finds features) and renders 320x240 in a
few milliseconds. It also yields an ambient/light decomposition (co-located point light
with 1/d^2 falloff), so schedule-driven inputs can be exercised. This is a test and
benchmark fixture, not the project's simulator (``lightning_pipe.sim``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

# Camera optical frame (x right, y down, z forward) looking along world +x, world z up.
_R_WORLD_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Corridor:
    """A corridor along world +x: walls at y = ±half_width, floor z = 0, ceiling z = height."""

    width: int = 320
    height: int = 240
    focal: float = 240.0
    half_width: float = 1.5
    ceiling: float = 2.6
    end_x: float = 30.0
    speed_m_per_frame: float = 0.04
    sway_m: float = 0.25
    yaw_deg: float = 8.0
    camera_height: float = 1.1
    baseline_m: float = 0.1
    texture_px: int = 512
    texel_m: float = 0.01
    seed: int = 0

    @property
    def intrinsics(self) -> dict[str, float]:
        return {"fx": self.focal, "fy": self.focal,
                "cx": (self.width - 1) / 2.0, "cy": (self.height - 1) / 2.0}

    def poses(self, n_frames: int) -> np.ndarray:
        """(n, 4, 4) camera-to-world poses of the left camera: forward with sway and yaw."""
        t = np.arange(n_frames, dtype=np.float64)
        x = self.speed_m_per_frame * t
        y = self.sway_m * np.sin(2 * np.pi * t / 90.0)
        z = np.full_like(t, self.camera_height) + 0.05 * np.sin(2 * np.pi * t / 37.0)
        yaw = np.deg2rad(self.yaw_deg) * np.sin(2 * np.pi * t / 70.0 + 0.5)
        rot = Rotation.from_euler("z", yaw.reshape(-1, 1)).as_matrix().reshape(-1, 3, 3)
        out = np.tile(np.eye(4), (n_frames, 1, 1))
        out[:, :3, :3] = rot @ _R_WORLD_FROM_OPTICAL
        out[:, :3, 3] = np.stack([x, y, z], axis=1)
        return out

    def _textures(self) -> np.ndarray:
        """(5, P, P) albedo textures in [0.05, 0.95]: multi-octave noise plus blocky patches."""
        import cv2

        rng = np.random.default_rng(self.seed)
        p = self.texture_px
        out = np.empty((5, p, p), dtype=np.float32)
        for s in range(5):
            acc = np.zeros((p, p), dtype=np.float32)
            for octave, weight in ((4, 0.5), (16, 1.0), (64, 0.8), (128, 0.4)):
                small = rng.random((octave, octave)).astype(np.float32)
                acc += weight * cv2.resize(small, (p, p), interpolation=cv2.INTER_CUBIC)
            blocks = rng.random((24, 24)).astype(np.float32)
            acc += 0.8 * cv2.resize(blocks, (p, p), interpolation=cv2.INTER_NEAREST)
            acc -= acc.min()
            acc = 0.15 + 0.6 * acc / max(float(acc.max()), 1e-6)
            # High-contrast marks (posters, tiles, stains): corners for the ORB detector.
            for _ in range(60):
                x0, y0 = (int(c) for c in rng.integers(0, p, 2))
                size = int(rng.integers(6, 40))
                value = float(rng.choice([0.03, 0.95]))
                if rng.random() < 0.5:
                    cv2.rectangle(acc, (x0, y0), (x0 + size, y0 + int(size * rng.uniform(0.4, 1.6))),
                                  value, thickness=-1)
                else:
                    cv2.circle(acc, (x0, y0), size // 2, value, thickness=-1)
            out[s] = np.clip(acc, 0.03, 0.95)
        return out

    def _cast(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-pixel surface id, texture coordinates (m) and distance for one camera pose."""
        k = self.intrinsics
        v, u = np.mgrid[0:self.height, 0:self.width].astype(np.float64)
        rays = np.stack([(u - k["cx"]) / k["fx"], (v - k["cy"]) / k["fy"],
                         np.ones_like(u)], axis=-1) @ pose[:3, :3].T
        origin = pose[:3, 3]
        planes = [(1, self.half_width), (1, -self.half_width), (2, 0.0), (2, self.ceiling),
                  (0, self.end_x)]
        best_t = np.full(u.shape, np.inf)
        surface = np.zeros(u.shape, dtype=np.int64)
        for index, (axis, offset) in enumerate(planes):
            d = rays[..., axis]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (offset - origin[axis]) / d
            hit = (t > 1e-6) & (t < best_t)
            best_t = np.where(hit, t, best_t)
            surface = np.where(hit, index, surface)
        points = origin + rays * best_t[..., None]
        # Texture coordinates: the two world axes spanning each plane.
        uv_axes = np.array([[0, 2], [0, 2], [0, 1], [0, 1], [1, 2]])[surface]
        tu = np.take_along_axis(points, uv_axes[..., :1], axis=-1)[..., 0]
        tv = np.take_along_axis(points, uv_axes[..., 1:], axis=-1)[..., 0]
        distance = best_t * np.linalg.norm(rays, axis=-1)
        cos_incidence = np.abs(np.take_along_axis(
            rays, np.array([1, 1, 2, 2, 0])[surface][..., None], axis=-1)[..., 0]) \
            / np.linalg.norm(rays, axis=-1)
        return surface, np.stack([tu, tv], axis=-1), distance, cos_incidence

    def render_components(self, pose: np.ndarray, textures: np.ndarray, ambient_level: float
                          ) -> tuple[np.ndarray, np.ndarray]:
        """Linear (ambient (H, W, 3), light per unit level (H, W, 1)) for one camera pose."""
        import cv2

        surface, uv, distance, cos_incidence = self._cast(pose)
        p = self.texture_px
        coords = np.mod(uv / self.texel_m, p).astype(np.float32)
        albedo = np.zeros(surface.shape, dtype=np.float32)
        for s in range(textures.shape[0]):
            sampled = cv2.remap(textures[s], coords[..., 0], coords[..., 1], cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_WRAP)
            albedo = np.where(surface == s, sampled, albedo)
        tint = np.array([1.0, 0.95, 0.85], dtype=np.float32)
        ambient = (ambient_level * albedo)[..., None] * tint
        falloff = (cos_incidence / np.maximum(distance, 0.3) ** 2).astype(np.float32)
        light = (1.2 * albedo * falloff)[..., None]
        return ambient.astype(np.float32), light.astype(np.float32)

    def frames(self, n_frames: int, ambient_level: float = 0.35, right: bool = False
               ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Yield (pose (4, 4), ambient, light) per frame; ``right`` renders the right camera."""
        textures = self._textures()
        shift = np.eye(4)
        shift[0, 3] = self.baseline_m
        for pose in self.poses(n_frames):
            yield pose, *self.render_components(pose @ shift if right else pose, textures,
                                                ambient_level)


def pose_to_tum(pose: np.ndarray) -> np.ndarray:
    """(4, 4) camera-to-world -> (7,) tx ty tz qx qy qz qw."""
    return np.concatenate([pose[:3, 3], Rotation.from_matrix(pose[:3, :3]).as_quat()])
