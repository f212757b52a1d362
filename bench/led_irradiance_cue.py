# SPDX-License-Identifier: GPL-3.0-or-later
"""Analysis: does the LED's irradiance map (what stereo depth gives) tell the ambient share?

CLID sees one image and gets the image-level ambient share of the robot's frames wrong in a
scene-dependent way (docs/clid.md: smoothing, photometry, viewpoints and a global
calibration were measured and fail). A fixed-exposure robot has a cue CLID does not use:
geometry. Its LED's irradiance at a surface point, E_L = I(θ) cos(θ_s) / d², follows from
the depth and normal that the stereo pair measures and from the LED's calibration, while the
ambient light does not fall with the distance from the robot. This asks how much of the
share a simple physical estimator recovers from that map, with no learning: per frame of
the 50 % capture I = A + 0.5 S (noise-free, clipped at white), a least-squares line
lum(I) ≈ α + β·lum(E_L) over the unclipped pixels, where β is the mean albedo times the
LED's level and α the mean ambient radiance (if albedo does not follow the distance), so
the estimated share is α / mean lum(I). E_L is rendered exactly here (the scene with albedo 1
and no gloss), an upper bound of what a stereo depth map gives.

The same estimator also runs on the irradiance a robot can compute: SGBM disparity of the
8-bit stereo pair (the pipeline's matcher settings) → depth → points, normals from their
image gradients, and the LED's law (inverse square, surface cosine, cone profile) from its
calibration; unmatched pixels count with the fitted pixels' share.

It prints per sequence the true and both estimated shares (median and 10th-90th
percentile), their logit correlation, and the relit 0 % luminance (share × the capture's
mean) against the truth, to set beside what ``bench/ambient_share.py`` printed for CLID.
Run it anywhere (it renders from the simulator; one core, a few minutes at 320 × 240):

    .venv/bin/python bench/led_irradiance_cue.py --stride 4
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.imaging import LUMA, linear_to_gray8
from lightning_pipe.sim.render import _irradiance, render_views  # the renderer's LED law
from lightning_pipe.sim.robot import VirtualRobot

WHITE = 0.999


def irradiance_renderer(renderer):
    """A copy of ``renderer`` whose light map is the LED's irradiance alone (albedo 1, no
    gloss): S' = E_L · colour · exposure / π."""
    flat = copy.copy(renderer)
    flat.ks = np.zeros_like(renderer.ks)
    flat._albedo = lambda q, *_: np.ones((3, len(q)), dtype=np.float32)  # noqa: SLF001
    return flat


def estimate_share(image: np.ndarray, irradiance: np.ndarray) -> float | None:
    """The image-level ambient share from the line lum(I) ≈ α + β lum(E_L) fitted over the
    unclipped, LED-lit pixels: α per fitted pixel, all of an unlit pixel (a window, beyond
    the cone), and the fitted pixels' share of a pixel that is clipped or has no irradiance
    (NaN: no stereo match)."""
    lum_i, lum_e = image @ LUMA, irradiance @ LUMA
    known = np.isfinite(lum_e)
    clipped = image.max(axis=-1) >= WHITE
    lit = known & (np.nan_to_num(lum_e) > 0)
    ok = lit & ~clipped
    if ok.sum() < 50 or np.ptp(lum_e[ok]) <= 0 or lum_i.sum() <= 0:
        return None
    beta, alpha = np.polyfit(lum_e[ok], lum_i[ok], 1)
    mean_ok = float(lum_i[ok].mean())
    if beta <= 0:       # brighter where the LED is weaker: nothing to read; all ambient
        alpha = mean_ok
    share_ok = float(np.clip(alpha, 0.0, mean_ok)) / max(mean_ok, 1e-9)
    unlit = known & ~lit
    unknown = ~unlit & ~ok
    ambient = share_ok * (lum_i[ok].sum() + lum_i[unknown].sum()) + lum_i[unlit].sum()
    return float(ambient / lum_i.sum())


def stereo_irradiance(left8: np.ndarray, right8: np.ndarray, camera, baseline_m: float,
                      light, facing: bool = False) -> np.ndarray:
    """(H, W, 3) LED irradiance (up to the flat render's scale, NaN where unmatched) from the
    8-bit stereo pair: SGBM disparity → depth → points, normals from the points' image
    gradients, then the LED's inverse-square, cosine and cone law from its calibration.
    ``facing``: every surface faces the LED (cosine 1), the most light the LED can put on a
    point at that distance, which needs no normals (the stereo map's weak part)."""
    from lightning_pipe.clid.stereo import StereoMatch, _sgbm  # noqa: PLC2701

    disparity = _sgbm(left8, right8, StereoMatch(max_disparity=64, block=5))
    depth = camera.fx * baseline_m / disparity                     # NaN where unmatched
    rays = camera.rays()                                           # (H, W, 3), z = 1
    points = rays * depth[..., None]
    if facing:
        normal = np.asarray(light.offset_m, np.float32)[None, None, :] - points
        normal /= np.linalg.norm(normal, axis=-1, keepdims=True) + 1e-12
    else:
        du = np.gradient(points, axis=1)
        dv = np.gradient(points, axis=0)
        normal = np.cross(du, dv)
        normal /= np.linalg.norm(normal, axis=-1, keepdims=True) + 1e-12
        flip = np.sum(normal * points, axis=-1) > 0                # face the camera
        normal[flip] *= -1
    flat_points = points.reshape(-1, 3).T.astype(np.float32)       # (3, N), camera frame
    e, ell = _irradiance(flat_points, normal.reshape(-1, 3).T.astype(np.float32),
                         np.asarray(light.offset_m, np.float32), light.intensity_cd, None,
                         0.0, light.radius_m)
    e = (e * light.profile(-ell[2])).reshape(depth.shape)           # beam axis: camera z
    return (e[..., None] * light.colour[None, None, :]).astype(np.float32)


def logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-4, 1 - 1e-4)
    return np.log(p / (1 - p))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="config.yaml")
    ap.add_argument("--stride", type=int, default=4, help="every n-th frame")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    args = ap.parse_args()
    sequences = yaml.safe_load(Path(args.config).read_text())["sequences"]
    level = 0.5
    every: dict[str, list[np.ndarray]] = {"true": [], "exact": [], "stereo": []}
    for name, spec in sequences.items():
        robot = VirtualRobot(spec.get("scenario", name), int(spec.get("seed", 0)),
                             width=args.width, height=args.height, stereo=True)
        flat = irradiance_renderer(robot.renderer)
        light = robot.renderer.light
        frames = range(0, min(len(robot), int(spec.get("frames", len(robot)))), args.stride)
        rows = []
        for i in frames:
            pose = robot.trajectory.matrices[i]
            (ambient, led), (ambient_r, led_r) = render_views(robot.renderer, pose, True,
                                                              robot.rig)
            (_, irradiance), = render_views(flat, pose, False)
            image = np.clip(ambient + level * led, 0.0, 1.0)
            right = np.clip(ambient_r + level * led_r, 0.0, 1.0)
            stereo = stereo_irradiance(linear_to_gray8(image), linear_to_gray8(right),
                                       robot.camera, robot.rig.baseline_m, light)
            exact, from_stereo = estimate_share(image, irradiance), estimate_share(image, stereo)
            if exact is None or from_stereo is None:
                continue
            mean_i = float((image @ LUMA).mean())
            true = float((np.clip(ambient, 0, 1) @ LUMA).mean()) / max(mean_i, 1e-9)
            rows.append((true, exact, from_stereo, mean_i))
        t, e, st, mean_i = (np.asarray(c) for c in zip(*rows, strict=True))
        every["true"].append(t)
        every["exact"].append(e)
        every["stereo"].append(st)
        parts = []
        for label, est in (("exact irradiance", e), ("stereo irradiance", st)):
            r = np.corrcoef(logit(t), logit(est))[0, 1]
            parts.append(f"{label} {np.median(est):.3f} [{np.percentile(est, 10):.3f}, "
                         f"{np.percentile(est, 90):.3f}] r {r:.2f} relit 0 % "
                         f"{np.sum(est * mean_i) / np.sum(t * mean_i) - 1:+.0%}")
        print(f"{name} ({spec.get('role')}, {len(t)} frames): share true {np.median(t):.3f} "
              f"[{np.percentile(t, 10):.3f}, {np.percentile(t, 90):.3f}]; "
              + "; ".join(parts), flush=True)
    t = np.concatenate(every["true"])
    for label in ("exact", "stereo"):
        est = np.concatenate(every[label])
        slope = np.polyfit(logit(t), logit(est), 1)[0]
        print(f"all {len(t)} frames, {label} irradiance: logit r "
              f"{np.corrcoef(logit(t), logit(est))[0, 1]:.2f}, slope {slope:.2f}")

if __name__ == "__main__":
    main()
