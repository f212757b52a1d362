"""Speed of the virtual robot: frames per second of rendering (A, S) and of sensor capture
at the default resolution, mono and stereo; optionally, how each fixed light level fails
on a scenario's frames.

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_sim.py [--scenario darklab] [--frames 40]
        [--stats] [--stride 2]

Times are CPU seconds of this process (``time.process_time``) and wall seconds; on a shared
machine the CPU figure is the one to compare.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lightning_pipe.imaging import LUMA
from lightning_pipe.sensor import SensorModel
from lightning_pipe.sim.render import render_views
from lightning_pipe.sim.robot import VirtualRobot, capture_dn, decode, noise_rng


def _timed(fn, n: int) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    for i in range(n):
        fn(i)
    return n / (time.process_time() - cpu), n / (time.perf_counter() - wall)


def bench(scenario: str, frames: int, width: int, height: int) -> None:
    robot = VirtualRobot(scenario, 0, width=width, height=height)
    poses = robot.trajectory.matrices
    step = max(1, len(poses) // frames)
    render_views(robot.renderer, poses[0], stereo=False)  # warm-up: textures, tables
    for stereo in (False, True):
        cpu, wall = _timed(lambda i, s=stereo: render_views(robot.renderer, poses[i * step], s),
                           frames)
        label = "stereo" if stereo else "mono  "
        print(f"render (A, S) {label} {width}x{height}: {cpu:6.1f} frames/s CPU "
              f"({wall:5.1f} wall)")
    ambient, light = robot.views(0)[0]
    sensor = SensorModel()
    cpu, wall = _timed(lambda i: capture_dn(ambient, light, 0.5, sensor,
                                            noise_rng(0, i, 0.5)), frames)
    print(f"sensor capture (mosaic + noise + clip), one camera: {cpu:6.1f} frames/s CPU "
          f"({wall:5.1f} wall)")
    cpu, wall = _timed(lambda i: decode(capture_dn(ambient, light, 0.5, sensor,
                                                   noise_rng(0, i, 0.5)), sensor), frames)
    print(f"capture + demosaic to linear (as ingest), one camera: {cpu:6.1f} frames/s CPU "
          f"({wall:5.1f} wall)")
    robot.reset()
    cpu, wall = _timed(lambda i: robot.step(0.5), frames)
    print(f"VirtualRobot.step (stereo render + 2 captures): {cpu:6.1f} frames/s CPU "
          f"({wall:5.1f} wall)")


def failure_stats(scenario: str, width: int, height: int, stride: int) -> None:
    """Fraction of frames where 0 % starves the image and 100 % saturates a reflective
    surface, from the rendered ground truth (noise-free, clipped at white)."""
    robot = VirtualRobot(scenario, 0, width=width, height=height, stereo=False)
    renderer = robot.renderer
    starved, blown, clipped_px, dark_px = [], [], [], []
    for i in range(0, len(robot), stride):
        pose = robot.trajectory.matrices[i]
        ambient, light = robot.views(i)[0]
        reflective = renderer.reflective_mask(renderer.surface_ids(pose))
        dark = np.clip(ambient, 0, 1) @ LUMA < 0.02
        clipped = (ambient + light >= 1.0).any(axis=-1) & reflective
        dark_px.append(dark.mean())
        clipped_px.append(clipped.sum())
        starved.append(dark.mean() > 0.5)
        blown.append(clipped.sum() >= 0.005 * clipped.size)
    n = len(starved)
    print(f"{scenario}: {n} frames (every {stride}th of {len(robot)}) at {width}x{height}")
    print(f"  0 %: {np.mean(starved):.2f} of frames have > 50 % of pixels below 2 % of white "
          f"(mean dark fraction {np.mean(dark_px):.2f})")
    print(f"  100 %: {np.mean(blown):.2f} of frames clip >= 0.5 % of the image on a reflective "
          f"surface (median clipped reflective pixels {np.median(clipped_px):.0f}, "
          f"max {np.max(clipped_px):.0f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="darklab")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--stats", action="store_true", help="also measure failure fractions")
    parser.add_argument("--stride", type=int, default=2)
    args = parser.parse_args()
    bench(args.scenario, args.frames, args.width, args.height)
    if args.stats:
        failure_stats(args.scenario, args.width, args.height, args.stride)


if __name__ == "__main__":
    main()
