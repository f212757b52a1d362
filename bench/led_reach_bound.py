# SPDX-License-Identifier: GPL-3.0-or-later
"""Analysis: does a physical lower bound on the ambient, from the LED's reach, fix CLID's dark
relit 0 % frames?

``bench/led_irradiance_cue.py`` showed that the stereo pair's LED-irradiance map is too noisy
for a line fit of the share, mostly through its normals. A weaker use of the same geometry
needs no normals: a surface of albedo ≤ 1 that faces the LED (cosine 1) at the distance the
stereo pair measures receives at most E_max = I(θ)/d² from it, so at level k the LED adds at
most k·E_max·exposure/π to a pixel, and whatever the capture holds beyond that must be
ambient: A ≥ I − k·S_max. On a frame whose walls are far away and bright in daylight the
bound is tight; near the robot it is zero. It can only raise an ambient that is too low.

In a finished main job this decomposes every n-th frame of each sequence's 50 % capture as
``relight`` does (calibration and Lee filter included), raises CLID's ambient pixel by pixel
to the bound computed from that capture's own 8-bit stereo pair (SGBM, the pipeline's matcher
settings; no bound where unmatched) and the simulator's LED calibration and exposure (what a
real robot would calibrate), and prints the relit 0 % mean luminance of both against the
real 0 % recording of the same frames, as a sequence mean (the sequence check's number) and
as a mean per-frame absolute error (which cancels nothing). Matte Lambertian surfaces obey the bound; a specular
lobe may exceed it: the share of pixels whose bound exceeds the real 0 % recording is printed. One core, a few minutes:

    .venv/bin/python bench/led_reach_bound.py --root JOB --stride 4
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
import yaml
from ambient_share import clid_params
from led_irradiance_cue import stereo_irradiance

from lightning_pipe.clid.checkpoint import load_model
from lightning_pipe.clid.config import model_config
from lightning_pipe.clid.infer import denoise_setting, iter_decomposed, match_training_resolution
from lightning_pipe.frames import FrameTable
from lightning_pipe.imaging import LUMA, linear_to_gray8
from lightning_pipe.sim.robot import VirtualRobot

VIOLATION = 0.02  # linear units: beyond a real 0 % capture's noise at these levels


def reach_bound(image: np.ndarray, led_max: np.ndarray, level: float) -> np.ndarray:
    """The least ambient the capture ``image`` at ``level`` can hold: what exceeds the most
    light the LED can add there (``led_max`` at full power; NaN, no bound, where unknown)."""
    bound = image - level * np.nan_to_num(led_max, nan=np.inf)
    return np.maximum(bound, 0.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, required=True, help="a finished main job")
    ap.add_argument("--stride", type=int, default=4, help="every n-th frame")
    ap.add_argument("--sequences", nargs="*", help="default: every sequence of the job")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = clid_params(args.root, None)
    model, meta = load_model(args.root / "results/clid/model.pt", expected=model_config(cfg),
                             device=torch.device("cpu"))
    sequences = yaml.safe_load((args.root / "config.yaml").read_text())["sequences"]
    for seq in args.sequences or list(sequences):
        spec = sequences[seq]
        capture = FrameTable(args.root / f"results/frames/{seq}/capture.parquet")
        reference = FrameTable(args.root / f"results/frames/{seq}/ref000.parquet")
        level = float(np.median(capture.levels))
        robot = VirtualRobot(spec.get("scenario", seq), int(spec.get("seed", 0)),
                             width=capture.width, height=capture.height, stereo=True)
        scale = robot.renderer.exposure / np.pi        # irradiance → recorded units, albedo 1
        match_training_resolution(model, meta, capture.height)
        rights = (img for _, imgs in capture.iter_images(16, right=True) for img in imgs)
        reals = (img for _, imgs in reference.iter_images(16) for img in imgs)
        rows, t = [], 0
        for batch in iter_decomposed(model, capture, 8, torch.device("cpu"), keep_images=True,
                                     denoise=denoise_setting(cfg, capture.metadata, capture.path)):
            for image, ambient in zip(batch["image"], batch["ambient"], strict=True):
                right, real = next(rights), next(reals)
                if t % args.stride == 0:
                    led_max = scale * stereo_irradiance(
                        linear_to_gray8(image), linear_to_gray8(right), robot.camera,
                        robot.rig.baseline_m, robot.renderer.light, facing=True)
                    clid = np.clip(ambient, 0.0, 1.0)
                    bound = reach_bound(image, led_max, level)
                    raised = np.maximum(clid, bound)
                    above = (bound @ LUMA) > (real @ LUMA) + VIOLATION
                    rows.append(((image @ LUMA).mean(), (clid @ LUMA).mean(),
                                 (raised @ LUMA).mean(), (real @ LUMA).mean(), above.mean()))
                t += 1
        total, clid, raised, real, above = np.asarray(rows, dtype=np.float64).T
        share_true = real / total
        bright = share_true >= 0.5
        print(f"{seq} ({spec.get('role')}, {len(total)} frames): relit 0 % luminance against "
              f"real: CLID {clid.mean() / real.mean() - 1:+.0%}, raised to the reach bound "
              f"{raised.mean() / real.mean() - 1:+.0%}; frames with true share ≥ 0.5: "
              f"{int(bright.sum())}" + (
                  f" (share true {np.median(share_true[bright]):.2f}, CLID "
                  f"{np.median(clid[bright] / total[bright]):.2f}, raised "
                  f"{np.median(raised[bright] / total[bright]):.2f})" if bright.any() else ""),
              flush=True)
        print(f"  {seq}: mean per-frame |relit 0 % − real| / real mean: CLID "
              f"{np.abs(clid - real).mean() / real.mean():.0%}, raised "
              f"{np.abs(raised - real).mean() / real.mean():.0%}; pixels whose bound exceeds "
              f"the real 0 % by > {VIOLATION}: {above.mean():.2%} (worst frame "
              f"{above.max():.2%})", flush=True)


if __name__ == "__main__":
    main()
