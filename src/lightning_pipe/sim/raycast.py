"""Pinhole cameras and an exact, vectorised ray caster for axis-aligned quads.

For each quad facing the camera, the quad is projected to the image, and only the pixels
inside its screen bounding box are intersected with it (one multiply per ray), updating
a depth buffer: the cost is that of a rasteriser, the result that of a ray tracer.
Ray directions have unit z in the camera frame, so the ray parameter is the depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightning_pipe.sim.scene import PLANE_AXES, Scene

NEAR_M = 0.02


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of an undistorted pinhole camera (OpenCV optical frame: x right, y down,
    z forward); pixel (0, 0)'s centre is at image coordinate (0, 0)."""

    width: int = 320
    height: int = 240
    fx: float = 240.0
    fy: float = 240.0
    cx: float | None = None
    cy: float | None = None

    @property
    def principal_point(self) -> tuple[float, float]:
        cx = (self.width - 1) / 2 if self.cx is None else self.cx
        cy = (self.height - 1) / 2 if self.cy is None else self.cy
        return cx, cy

    @classmethod
    def scaled(cls, width: int, height: int, focal_per_width: float = 0.75) -> PinholeCamera:
        """Same field of view at another resolution (default 240 px focal at 320 px)."""
        f = focal_per_width * width
        return cls(width, height, f, f)

    def rays(self) -> np.ndarray:
        """(H, W, 3) camera-frame ray directions with z = 1."""
        cx, cy = self.principal_point
        y, x = np.mgrid[0:self.height, 0:self.width].astype(np.float64)
        return np.stack([(x - cx) / self.fx, (y - cy) / self.fy, np.ones_like(x)], axis=-1)


def _clip_near(corners_cam: np.ndarray, near: float) -> np.ndarray:
    """Clip a convex polygon (N, 3) to z >= near (Sutherland-Hodgman, one plane)."""
    out = []
    n = len(corners_cam)
    for i in range(n):
        a, b = corners_cam[i], corners_cam[(i + 1) % n]
        a_in, b_in = a[2] >= near, b[2] >= near
        if a_in:
            out.append(a)
        if a_in != b_in:
            s = (near - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.array(out).reshape(-1, 3)


def screen_boxes(scene: Scene, camera: PinholeCamera, rotation: np.ndarray,
                 origin: np.ndarray) -> list[tuple[int, int, int, int, int]]:
    """(quad, x0, x1, y0, y1) pixel bounding boxes of the quads that face the camera."""
    cx, cy = camera.principal_point
    front = scene.quad_facing * (origin[scene.quad_axis] - scene.quad_coord) > 0
    cam = (scene.quad_corners - origin) @ rotation  # (Q, 4, 3) world -> camera
    boxes = []
    for q in np.flatnonzero(front):
        pts = cam[q]
        if pts[:, 2].min() < NEAR_M:
            if pts[:, 2].max() < NEAR_M:
                continue
            pts = _clip_near(pts, NEAR_M)
        u = camera.fx * pts[:, 0] / pts[:, 2] + cx
        v = camera.fy * pts[:, 1] / pts[:, 2] + cy
        x0 = max(int(np.floor(u.min())) - 1, 0)
        x1 = min(int(np.ceil(u.max())) + 2, camera.width)
        y0 = max(int(np.floor(v.min())) - 1, 0)
        y1 = min(int(np.ceil(v.max())) + 2, camera.height)
        if x0 < x1 and y0 < y1:
            boxes.append((int(q), x0, x1, y0, y1))
    return boxes


def cast(scene: Scene, camera: PinholeCamera, rays_world: np.ndarray, rotation: np.ndarray,
         origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest front-facing quad per pixel: (quad index (H, W) int64, -1 for none; depth)."""
    h, w = camera.height, camera.width
    depth = np.full((h, w), np.inf, dtype=np.float64)
    hit_quad = np.full((h, w), -1, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / rays_world
    for q, x0, x1, y0, y1 in screen_boxes(scene, camera, rotation, origin):
        axis = scene.quad_axis[q]
        ua, va = PLANE_AXES[int(axis)]
        block = rays_world[y0:y1, x0:x1]
        with np.errstate(invalid="ignore"):
            t = (scene.quad_coord[q] - origin[axis]) * inverse[y0:y1, x0:x1, axis]
            u = origin[ua] + t * block[..., ua]
            v = origin[va] + t * block[..., va]
            lo, hi = scene.quad_lo[q], scene.quad_hi[q]
            hit = ((t > NEAR_M) & (t < depth[y0:y1, x0:x1]) & (u >= lo[0]) & (u <= hi[0])
                   & (v >= lo[1]) & (v <= hi[1]))
        np.copyto(depth[y0:y1, x0:x1], t, where=hit)
        hit_quad[y0:y1, x0:x1][hit] = q
    return hit_quad, depth
