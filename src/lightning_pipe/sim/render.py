"""Physically based rendering of the two images the relighting model needs per view:
the ambient image A and the onboard light's contribution S per unit level k.

Radiometry: lamps (candela) give irradiance E = I(theta) cos(theta_s) / (d^2 + r^2)
(inverse square, cosine term, disk-regularised near field); surfaces reflect
albedo/pi (Lambertian) plus a normalised Blinn-Phong lobe ks (s+8)/(8 pi) (n.h)^s;
emissive quads add their own radiance. One fixed exposure gain maps radiance (nits) to
the sensor's linear unit (1.0 = white level). Because the co-located LED adds light
linearly, a capture at level k is exactly A + k * S before the sensor clips and adds
noise -- the superposition the paper's CLID model assumes, here exact by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightning_pipe.sim.colour import cct_to_rgb
from lightning_pipe.sim.raycast import PinholeCamera, cast
from lightning_pipe.sim.scene import PLANE_AXES, Scene
from lightning_pipe.sim.textures import get_texture

# Linear sensor units per nit (cd/m^2) at the fixed exposure. Calibrated with
# lightning_pipe.sim.exposure.calibrate_exposure (all scenarios, seed 0, every 3rd frame,
# 160x120) so that the scenarios at 50 % light are neutral on average (mean linear
# luminance 0.18), not per frame. Recalibrate when scenarios or the LED change. (Calibrated
# before the inspection stops existed: over the frames where the robot moves it still gives
# 0.19 at 48x36; a stop repeats one bright view ~40 times and is left out of that mean.)
EXPOSURE_PER_NIT = 0.0246


@dataclass(frozen=True)
class OnboardLight:
    """The robot's LED: beside the lens, ~120 degree cone, slightly blue-white.

    ``offset_m`` is its position in the left camera's optical frame (x right, y down);
    the beam axis is the camera's z axis. At level k its intensity is k * intensity_cd *
    profile(theta), profile = cos^beam_exponent(theta) * smoothstep over the cone edge.
    """

    intensity_cd: float = 1000.0
    cct_k: float = 6500.0
    tint: tuple[float, float, float] = (0.93, 1.0, 1.1)
    offset_m: tuple[float, float, float] = (0.06, -0.03, 0.0)
    inner_deg: float = 45.0
    outer_deg: float = 70.0
    beam_exponent: float = 1.0
    radius_m: float = 0.02

    @property
    def colour(self) -> np.ndarray:
        return cct_to_rgb(self.cct_k, self.tint)

    def profile(self, cos_theta: np.ndarray) -> np.ndarray:
        """Relative intensity at angle theta from the beam axis (1 on axis)."""
        c_in, c_out = np.cos(np.radians(self.inner_deg)), np.cos(np.radians(self.outer_deg))
        s = np.clip((cos_theta - c_out) / (c_in - c_out), 0.0, 1.0)
        return s * s * (3 - 2 * s) * np.clip(cos_theta, 0.0, None) ** self.beam_exponent


class Renderer:
    """Renders (A, S) of a scene for any camera pose; per-scene tables are built once.

    Shading works on structure-of-arrays (3, N) float32 vectors over all hit pixels, so
    every step is a handful of contiguous numpy passes.
    """

    def __init__(self, scene: Scene, camera: PinholeCamera, light: OnboardLight | None = None,
                 exposure: float = EXPOSURE_PER_NIT, ambient_scale: float = 1.0):
        self.scene = scene
        self.camera = camera
        self.light = light or OnboardLight()
        self.exposure = float(exposure)
        self.ambient_scale = float(ambient_scale)
        self.rays_cam = camera.rays()
        self.ray_norm = np.linalg.norm(self.rays_cam, axis=-1).reshape(-1).astype(np.float32)
        self.materials = [scene.material(i) for i in range(len(scene.material_names))]
        self.textures = [get_texture(m.texture) for m in self.materials]
        f32 = np.float32
        self.tint = np.array([np.multiply(m.tint, m.gain) for m in self.materials], dtype=f32)
        self.offset = np.array([m.offset for m in self.materials], dtype=f32)
        self.ks = np.array([m.specular for m in self.materials], dtype=f32)
        self.shininess = np.array([m.shininess for m in self.materials], dtype=f32)
        self.spec_tint = np.array([m.specular_tint for m in self.materials], dtype=f32).T.copy()
        self.emission = np.array([m.emission_nits * cct_to_rgb(m.emission_cct_k)
                                  if m.emissive else np.zeros(3) for m in self.materials],
                                 dtype=f32).T.copy()
        self.is_emissive = np.array([m.emissive for m in self.materials])
        self.light_colours = np.array([cct_to_rgb(li.cct_k) for li in scene.lights],
                                      dtype=f32).reshape(-1, 3)
        self.quad_normal = scene.quad_normal.T.astype(f32).copy()  # (3, Q)
        self.zone_fill = scene.zone_fill.T.astype(f32).copy()      # (3, Z + 1)
        self._build_uv_tables()

    def _build_uv_tables(self) -> None:
        """Per quad: texture u = P[u_axis] * u_mul - u_sub (same for v); texels per metre."""
        s = self.scene
        n = len(s.quads)
        self.u_axis = np.zeros(n, np.int64)
        self.v_axis = np.zeros(n, np.int64)
        mul = np.ones((n, 2))
        sub = np.zeros((n, 2))
        density = np.ones(n)
        for i, q in enumerate(s.quads):
            mat = s.materials[q.material]
            ua, va = PLANE_AXES[q.axis]
            if q.axis == 2:           # floors/ceilings: u along x, v along y
                sign = np.array([1.0, 1.0])
            else:                     # walls: u to the viewer's right, v downwards
                sign = np.array([float(q.facing) if q.axis == 0 else -float(q.facing), -1.0])
            self.u_axis[i], self.v_axis[i] = ua, va
            if mat.mapping == "fit":
                ends = np.array([[q.lo[0], q.hi[0]], [q.lo[1], q.hi[1]]]) * sign[:, None]
                scale = 1.0 / (ends.max(axis=1) - ends.min(axis=1))
                mul[i], sub[i] = sign * scale, ends.min(axis=1) * scale
            else:
                mul[i] = sign / mat.tile_m
            tex = get_texture(mat.texture)
            density[i] = np.sqrt(tex.width * abs(mul[i, 0]) * tex.height * abs(mul[i, 1]))
        self.uv_mul = mul.T.astype(np.float32).copy()
        self.uv_sub = sub.T.astype(np.float32).copy()
        self.texel_density = density.astype(np.float32)

    def surface_ids(self, cam_to_world: np.ndarray) -> np.ndarray:
        """(H, W) index of the quad seen at each pixel (-1: nothing), for analysis."""
        pose = np.asarray(cam_to_world, dtype=np.float64)
        rays = self.rays_cam @ pose[:3, :3].T
        return cast(self.scene, self.camera, rays, pose[:3, :3], pose[:3, 3])[0]

    def reflective_mask(self, surface_ids: np.ndarray) -> np.ndarray:
        """Pixels showing a reflective material (Material.reflective)."""
        table = np.array([self.scene.materials[q.material].reflective for q in self.scene.quads]
                         + [False])
        return table[surface_ids]

    # ------------------------------------------------------------------ shading
    def render(self, cam_to_world: np.ndarray, light_position: np.ndarray,
               light_axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A, S), each (H, W, 3) float32 in the linear unit, for a camera-to-world pose
        (4x4) and the onboard light's world position and beam axis (unit vector)."""
        cam = self.camera
        pose = np.asarray(cam_to_world, dtype=np.float64)
        rotation, origin = pose[:3, :3], pose[:3, 3]
        rays = self.rays_cam @ rotation.T
        hit_quad, depth = cast(self.scene, cam, rays, rotation, origin)
        n_pix = cam.height * cam.width
        flat_hit = hit_quad.reshape(-1)
        pix = np.flatnonzero(flat_hit >= 0)
        ambient = np.zeros((3, n_pix), dtype=np.float32)
        flash = np.zeros((3, n_pix), dtype=np.float32)
        if len(pix):
            full = len(pix) == n_pix
            q = flat_hit if full else flat_hit[pix]
            d = rays.reshape(-1, 3).T.astype(np.float32)
            dist = depth.reshape(-1).astype(np.float32) * self.ray_norm
            norm = self.ray_norm
            if not full:
                d, dist, norm = d[:, pix], dist[pix], norm[pix]
            view = d / -norm                                   # unit, towards the camera
            points = origin.astype(np.float32)[:, None] - view * dist
            a_pix, s_pix = self._shade(q, points, view, dist,
                                       np.asarray(light_position, dtype=np.float32),
                                       np.asarray(light_axis, dtype=np.float32))
            if full:
                ambient, flash = a_pix, s_pix
            else:
                ambient[:, pix], flash[:, pix] = a_pix, s_pix
        shape = (cam.height, cam.width, 3)
        return (np.ascontiguousarray(ambient.T).reshape(shape),
                np.ascontiguousarray(flash.T).reshape(shape))

    def _albedo(self, q: np.ndarray, mat: np.ndarray, points: np.ndarray, distance: np.ndarray,
                cos_view: np.ndarray) -> np.ndarray:
        """(3, N) albedo, texture-mapped with a level of detail matched to the footprint."""
        n = len(q)
        flat = points.reshape(-1)
        ramp = np.arange(n)
        u = np.take(flat, np.take(self.u_axis, q) * n + ramp) * np.take(self.uv_mul[0], q)
        u -= np.take(self.uv_sub[0], q)
        v = np.take(flat, np.take(self.v_axis, q) * n + ramp) * np.take(self.uv_mul[1], q)
        v -= np.take(self.uv_sub[1], q)
        footprint = distance / (np.float32(self.camera.fx) * np.sqrt(np.maximum(cos_view, 0.05)))
        lod = np.log2(np.maximum(footprint * np.take(self.texel_density, q), 1e-6))
        albedo = np.empty((n, 3), dtype=np.float32)
        counts = np.bincount(mat, minlength=len(self.materials))
        for m in np.flatnonzero(counts):
            sel = slice(None) if counts[m] == n else np.flatnonzero(mat == m)
            tex = self.textures[m].sample(u[sel], v[sel], lod[sel])
            tex *= self.tint[m]
            tex += self.offset[m]
            albedo[sel] = tex
        np.clip(albedo, 0.0, 0.95, out=albedo)
        return np.ascontiguousarray(albedo.T)

    def _shade(self, q: np.ndarray, points: np.ndarray, view: np.ndarray, distance: np.ndarray,
               light_position: np.ndarray, light_axis: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        scene = self.scene
        mat = np.take(scene.quad_material, q)
        normal = np.take(self.quad_normal, q, axis=1)
        cos_view = np.abs(_dot(normal, view))
        albedo = self._albedo(q, mat, points, distance, cos_view)
        ks = np.take(self.ks, mat)
        glossy = bool(ks.any())
        log_shine = (np.take(self.shininess, mat), ks * (np.take(self.shininess, mat) + 8)
                     * np.float32(1 / (8 * np.pi)))
        zone = np.take(scene.quad_zone, q)
        spec_tint = np.take(self.spec_tint, mat, axis=1)

        scale = np.float32(self.ambient_scale)
        irradiance = np.take(self.zone_fill, zone, axis=1) * scale   # indirect fill (lux)
        specular = np.zeros_like(irradiance)
        for j, lamp in enumerate(scene.lights):
            lit = np.take(scene.light_zone_mask[j], zone)
            if not lit.any():
                continue
            direction = None if lamp.direction is None else np.asarray(lamp.direction, np.float32)
            e, ell = _irradiance(points, normal, np.asarray(lamp.position, np.float32),
                                 lamp.intensity_cd, direction, lamp.exponent, lamp.radius_m)
            e *= lit
            colour = (self.light_colours[j] * scale)[:, None]
            irradiance += e * colour
            if glossy:
                specular += (e * self._lobe(normal, view, ell, log_shine)) * colour
        ambient = albedo * irradiance
        ambient *= np.float32(1 / np.pi)
        if glossy:
            ambient += specular * spec_tint

        led = self.light
        e, ell = _irradiance(points, normal, light_position, led.intensity_cd, None, 0.0,
                             led.radius_m)
        e *= led.profile(-(light_axis @ ell)).astype(np.float32)
        flash = albedo * (e * np.float32(1 / np.pi))
        if glossy:
            flash += (e * self._lobe(normal, view, ell, log_shine)) * spec_tint
        flash *= led.colour[:, None]

        if self.is_emissive.any():
            emissive = np.flatnonzero(np.take(self.is_emissive, mat))
            if len(emissive):  # light sources: own radiance, no reflection of the LED
                ambient[:, emissive] = np.take(self.emission, mat[emissive], axis=1) * scale
                flash[:, emissive] = 0.0
        ambient *= np.float32(self.exposure)
        flash *= np.float32(self.exposure)
        return ambient, flash

    @staticmethod
    def _lobe(normal: np.ndarray, view: np.ndarray, ell: np.ndarray,
              shine: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Normalised Blinn-Phong ks (s + 8) / (8 pi) (n.h)^s, zero where ks = 0."""
        exponent, norm = shine
        half = view + ell
        nh = _dot(normal, half) / np.sqrt(_dot(half, half) + np.float32(1e-20))
        np.clip(nh, np.float32(1e-30), 1.0, out=nh)
        return norm * np.exp(exponent * np.log(nh))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (3, N) arrays."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _irradiance(points: np.ndarray, normal: np.ndarray, position: np.ndarray, intensity: float,
                direction: np.ndarray | None, exponent: float, radius: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Irradiance (lux) at (3, N) points from a small source and unit vectors towards it.

    E = I0 cos^p(emitter angle) cos(surface angle) / (d^2 + r^2), zero behind the surface.
    """
    to_light = position[:, None] - points
    d2 = _dot(to_light, to_light)
    ell = to_light / np.sqrt(d2)
    e = _dot(normal, ell)
    np.clip(e, 0.0, None, out=e)
    e *= np.float32(intensity) / (d2 + np.float32(radius * radius))
    if direction is not None:
        emit = -(direction @ ell)
        np.clip(emit, 0.0, None, out=emit)
        e *= emit if exponent == 1.0 else emit ** np.float32(exponent)
    return e, ell


@dataclass(frozen=True)
class StereoRig:
    """Left camera at the pose, right camera ``baseline_m`` along its x axis, LED at
    ``light.offset_m`` in the left camera frame; both cameras see the same LED."""

    baseline_m: float = 0.12

    def right_pose(self, cam_to_world: np.ndarray) -> np.ndarray:
        right = np.array(cam_to_world, dtype=np.float64, copy=True)
        right[:3, 3] = right[:3, 3] + right[:3, 0] * self.baseline_m
        return right


def render_views(renderer: Renderer, cam_to_world: np.ndarray, stereo: bool,
                 rig: StereoRig | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(A, S)] of the left camera, and of the right one when ``stereo``."""
    rig = rig or StereoRig()
    pose = np.asarray(cam_to_world, dtype=np.float64)
    light_position = pose[:3, :3] @ np.asarray(renderer.light.offset_m) + pose[:3, 3]
    light_axis = pose[:3, 2]
    views = [renderer.render(pose, light_position, light_axis)]
    if stereo:
        views.append(renderer.render(rig.right_pose(pose), light_position, light_axis))
    return views
