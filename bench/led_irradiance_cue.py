# SPDX-License-Identifier: GPL-3.0-or-later
"""Analysis: does the LED's irradiance map (what stereo depth gives) tell the ambient share?

CLID sees one image and gets the image-level ambient share of the robot's frames wrong in a
scene-dependent way (README, CLID: smoothing, photometry, viewpoints and a global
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

It prints per sequence the true and estimated share (median and 10th-90th percentile), their
logit correlation, and the relit 0 % luminance (share × the capture's mean) against the
truth, next to what ``bench/ambient_share.py`` printed for CLID. Run it anywhere (it renders
from the simulator; one core, about a minute per sequence at 160 × 120):

    .venv/bin/python bench/led_irradiance_cue.py --stride 4
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.imaging import LUMA
from lightning_pipe.sim.render import render_views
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
    the cone), and the fitted pixels' share of a clipped one."""
    lum_i, lum_e = image @ LUMA, irradiance @ LUMA
    clipped = image.max(axis=-1) >= WHITE
    lit = lum_e > 0
    ok = lit & ~clipped
    if ok.sum() < 50 or np.ptp(lum_e[ok]) <= 0 or lum_i.sum() <= 0:
        return None
    beta, alpha = np.polyfit(lum_e[ok], lum_i[ok], 1)
    mean_ok = float(lum_i[ok].mean())
    if beta <= 0:       # brighter where the LED is weaker: nothing to read; all ambient
        alpha = mean_ok
    share_ok = float(np.clip(alpha, 0.0, mean_ok)) / max(mean_ok, 1e-9)
    ambient = (share_ok * lum_i[ok].sum() + lum_i[~lit & ~clipped].sum()
               + share_ok * lum_i[clipped & lit].sum() + lum_i[clipped & ~lit].sum())
    return float(ambient / lum_i.sum())


def logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-4, 1 - 1e-4)
    return np.log(p / (1 - p))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="config.yaml")
    ap.add_argument("--stride", type=int, default=4, help="every n-th frame")
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    args = ap.parse_args()
    sequences = yaml.safe_load(Path(args.config).read_text())["sequences"]
    level = 0.5
    every_true, every_est = [], []
    for name, spec in sequences.items():
        robot = VirtualRobot(spec.get("scenario", name), int(spec.get("seed", 0)),
                             width=args.width, height=args.height, stereo=False)
        flat = irradiance_renderer(robot.renderer)
        frames = range(0, min(len(robot), int(spec.get("frames", len(robot)))), args.stride)
        true, est, relit_true, relit_est = [], [], [], []
        for i in frames:
            (ambient, light), = render_views(robot.renderer, robot.trajectory.matrices[i], False)
            (_, irradiance), = render_views(flat, robot.trajectory.matrices[i], False)
            image = np.clip(ambient + level * light, 0.0, 1.0)
            est_share = estimate_share(image, irradiance)
            if est_share is None:
                continue
            mean_i = float((image @ LUMA).mean())
            true.append(float((np.clip(ambient, 0, 1) @ LUMA).mean()) / max(mean_i, 1e-9))
            est.append(est_share)
            relit_true.append(true[-1] * mean_i)
            relit_est.append(est_share * mean_i)
        t, e = np.asarray(true), np.asarray(est)
        every_true.append(t)
        every_est.append(e)
        r = np.corrcoef(logit(t), logit(e))[0, 1] if len(t) > 2 else float("nan")
        print(f"{name} ({spec.get('role')}, {len(t)} frames): share true {np.median(t):.3f} "
              f"[{np.percentile(t, 10):.3f}, {np.percentile(t, 90):.3f}], LED-irradiance "
              f"estimate {np.median(e):.3f} [{np.percentile(e, 10):.3f}, "
              f"{np.percentile(e, 90):.3f}], logit r {r:.2f}; relit 0 % luminance against "
              f"the truth {np.mean(relit_est) / np.mean(relit_true) - 1:+.0%}", flush=True)
    t, e = np.concatenate(every_true), np.concatenate(every_est)
    slope = np.polyfit(logit(t), logit(e), 1)[0]
    print(f"all {len(t)} frames: logit r {np.corrcoef(logit(t), logit(e))[0, 1]:.2f}, "
          f"slope {slope:.2f}")


if __name__ == "__main__":
    main()
