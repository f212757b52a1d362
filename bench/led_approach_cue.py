# SPDX-License-Identifier: GPL-3.0-or-later
"""Analysis: does the LED's change as the robot approaches a surface tell the ambient share?

A fixed-exposure robot sees a surface point twice as it drives: I_t = A + L_t and, Δ frames
later, I_t+Δ = A + r·L_t, where the ambient A of a matte point does not change and the LED's
part grows by r = E_t+Δ / E_t (inverse square, surface cosine and beam profile of the
co-located LED). With r from geometry, L_t = (I_t+Δ − I_t) / (r − 1) and the share is
1 − L_t / I_t: no learning, no albedo. This is an upper bound of what the cue holds: the
geometry is the simulator's exact one (depth, normals, poses, visibility), the images are
noise-free, and brightness is compared in blocks of B × B pixels (the texture's footprint
changes with the distance, so single pixels do not match). Three ratios are compared:
``exact`` (the renderer's own LED maps at both frames: the identity, a check), ``geometry``
(distance, normal and profile), ``distance`` (inverse square and profile only, what a depth
map gives without normals). Blocks with |r − 1| < 0.15 are skipped (no leverage), as are
clipped pixels.

The estimator's conditioning: share = 1 − L/I, so a relative error ε in r − 1 moves the
share by about ε·(1 − share), i.e. by ε·(1 − share)/share relative to itself. At darklab's
share (≈ 0.05) a 5 % ratio error is a 95 % share error; at tunnel_in's daylight (0.7) 2 %.

It prints per sequence the luminance-weighted share of the blocks used, true and estimated
with each ratio, the relative error of the sum (the sequence check's kind of number), and
the spread of geometry's ratio against the exact one. One core, a few minutes:

    .venv/bin/python bench/led_approach_cue.py --stride 8 --delta 5
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.imaging import LUMA
from lightning_pipe.sim.raycast import cast
from lightning_pipe.sim.render import _irradiance, render_views  # the renderer's LED law
from lightning_pipe.sim.robot import VirtualRobot

WHITE = 0.999
MIN_LEVERAGE = 0.15


def led_factor(robot: VirtualRobot, pose: np.ndarray, points: np.ndarray, normals: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The co-located LED's relative irradiance at world ``points`` from camera ``pose``, by
    the renderer's own law: (with the surface cosine, with every surface facing the LED)."""
    light = robot.renderer.light
    position = (pose[:3, :3] @ np.asarray(light.offset_m) + pose[:3, 3]).astype(np.float32)
    pts = np.ascontiguousarray(points.T, dtype=np.float32)
    e, ell = _irradiance(pts, np.ascontiguousarray(normals.T, dtype=np.float32), position,
                         1.0, None, 0.0, light.radius_m)
    facing, _ = _irradiance(pts, ell, position, 1.0, None, 0.0, light.radius_m)
    profile = light.profile(-(pose[:3, 2] @ ell))
    return e * profile, facing * profile


def block_share(ids: np.ndarray, lum0: np.ndarray, lum1: np.ndarray, ratio: np.ndarray,
                ambient0: np.ndarray, min_pixels: int) -> tuple[float, float] | None:
    """(true, estimated) luminance-weighted ambient share over the blocks ``ids`` with
    leverage: block means of I_t, I_t+Δ and the ratio (weighted by I_t), L = ΔI / (r − 1)."""
    count = np.bincount(ids)
    m0, m1 = np.bincount(ids, lum0), np.bincount(ids, lum1)
    r = np.bincount(ids, ratio * lum0) / np.maximum(m0, 1e-12)
    keep = (count >= min_pixels) & (np.abs(r - 1) > MIN_LEVERAGE) & (m0 > 0)
    if keep.sum() < 5:
        return None
    led = np.clip((m1[keep] - m0[keep]) / (r[keep] - 1), 0.0, m0[keep])
    true = np.bincount(ids, ambient0, minlength=len(m0))[keep].sum() / m0[keep].sum()
    return float(true), float(1.0 - led.sum() / m0[keep].sum())


def frame_pair(robot: VirtualRobot, t: int, delta: int, level: float, block: int
               ) -> dict[str, tuple[float, float] | None] | None:
    """The block shares of frame t from its brightness Δ frames later, for each ratio."""
    cam, renderer = robot.camera, robot.renderer
    fx, fy = cam.fx, cam.fy
    cx, cy = cam.principal_point
    poses = robot.trajectory.matrices[t], robot.trajectory.matrices[t + delta]
    views, hits, depths = [], [], []
    for pose in poses:
        (ambient, led), = render_views(renderer, pose, False)
        views.append((ambient, led, np.clip(ambient + level * led, 0.0, 1.0)))
        hit, depth = cast(renderer.scene, cam, renderer.rays_cam @ pose[:3, :3].T,
                          pose[:3, :3], pose[:3, 3])
        hits.append(hit)
        depths.append(depth)
    seen = (hits[0] >= 0) & np.isfinite(depths[0])
    rows, cols = np.nonzero(seen)
    points = (renderer.rays_cam * depths[0][..., None])[seen] @ poses[0][:3, :3].T + poses[0][:3, 3]
    normals = renderer.quad_normal.T[hits[0][seen]]
    later = (points - poses[1][:3, 3]) @ poses[1][:3, :3]
    z = later[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(fx * later[:, 0] / z + cx).astype(np.int64)
        v = np.rint(fy * later[:, 1] / z + cy).astype(np.int64)
    inside = (z > 0.1) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
    ui, vi = u[inside], v[inside]
    visible = np.zeros_like(inside)
    visible[inside] = np.abs(depths[1][vi, ui] - z[inside]) < 0.02 * z[inside] + 0.01
    ui, vi = u[visible], v[visible]
    (a0, s0, i0), (_, s1, i1) = views
    unclipped = (i0.max(-1)[seen][visible] < WHITE) & (i1.max(-1)[vi, ui] < WHITE)
    lum0 = (i0 @ LUMA)[seen][visible][unclipped]
    lum1 = (i1 @ LUMA)[vi, ui][unclipped]
    amb0 = (np.clip(a0, 0.0, 1.0) @ LUMA)[seen][visible][unclipped]
    ids = ((rows // block) * (cam.width // block + 1) + cols // block)[visible][unclipped]
    if len(ids) == 0:
        return None
    f0 = led_factor(robot, poses[0], points[visible][unclipped], normals[visible][unclipped])
    f1 = led_factor(robot, poses[1], points[visible][unclipped], normals[visible][unclipped])
    with np.errstate(divide="ignore", invalid="ignore"):
        exact = (s1 @ LUMA)[vi, ui][unclipped] / (s0 @ LUMA)[seen][visible][unclipped]
    ratios = {"exact": exact, "geometry": f1[0] / f0[0], "distance": f1[1] / f0[1]}
    out: dict[str, tuple[float, float] | None] = {}
    for name, ratio in ratios.items():
        ok = np.isfinite(ratio)
        out[name] = block_share(ids[ok], lum0[ok], lum1[ok], ratio[ok], amb0[ok],
                                block * block // 2)
    good = np.isfinite(exact) & (exact > 0)
    out["spread"] = tuple(np.percentile(ratios["geometry"][good] / exact[good], [10, 90])) \
        if good.any() else None
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="config.yaml")
    ap.add_argument("--stride", type=int, default=8, help="every n-th frame")
    ap.add_argument("--delta", type=int, default=5, help="frames between the two views")
    ap.add_argument("--block", type=int, default=8, help="pixels per block side")
    ap.add_argument("--sequences", nargs="*", help="default: every sequence of the config")
    args = ap.parse_args()
    sequences = yaml.safe_load(Path(args.config).read_text())["sequences"]
    level = 0.5
    for name in args.sequences or list(sequences):
        spec = sequences[name]
        robot = VirtualRobot(spec.get("scenario", name), int(spec.get("seed", 0)),
                             width=320, height=240, stereo=False)
        frames = min(len(robot), int(spec.get("frames", len(robot))))
        sums = {k: [0.0, 0.0, 0] for k in ("exact", "geometry", "distance")}
        spreads = []
        for t in range(0, frames - args.delta, args.stride):
            pair = frame_pair(robot, t, args.delta, level, args.block)
            if pair is None:
                continue
            for key, acc in sums.items():
                got = pair[key]
                if got is not None:
                    acc[0] += got[0]
                    acc[1] += got[1]
                    acc[2] += 1
            if pair["spread"] is not None:
                spreads.append(pair["spread"])
        parts = [f"{key} {acc[1] / acc[2]:.3f} ({acc[1] / acc[0] - 1:+.0%} of true "
                 f"{acc[0] / acc[2]:.3f}, {acc[2]} frames)" if acc[2] else f"{key}: no frame"
                 for key, acc in sums.items()]
        spread = np.median(np.asarray(spreads), axis=0) if spreads else (np.nan, np.nan)
        print(f"{name} ({spec.get('role')}): mean share of the blocks used: " + "; ".join(parts)
              + f"; geometry/exact ratio p10-p90 {spread[0]:.3f}-{spread[1]:.3f}", flush=True)


if __name__ == "__main__":
    main()
