# SPDX-License-Identifier: GPL-3.0-or-later
"""How much of the view survives each light level at an inspection stop, by distance.

The inspection stops of the default world (``lightning_pipe.sim.scenarios.inspection_stop``) face a
glass-fronted display for 3 s. Whether a light level keeps stereo tracking there depends on
how close the robot stands. For every scenario with a stop this takes the pose halfway
through the hold, moves it back or forth along the view direction to each ``--distances``
value (metres from the wall, measured along the floor normal), renders the left camera and
records it at each ``--levels`` value with the virtual robot's sensor model. It prints, per
(distance, level), the share of pixels at the white point in any channel and the number of
ORB keypoints of the SLAM's own 8-bit conversion (same extractor settings as the SLAM's
defaults: 1000 features, 8 levels, scale 1.2, FAST 8).

This is how the stop distance was chosen, on darklab (a training sequence) alone:

    .venv/bin/python bench/inspection_stop.py --scenario darklab
"""

from __future__ import annotations

import argparse
import sys

import cv2
import numpy as np

from lightning_pipe.imaging import linear_to_gray8
from lightning_pipe.sim.render import render_views
from lightning_pipe.sim.robot import VirtualRobot, capture_dn, decode, noise_rng
from lightning_pipe.sim.scenarios import build_scenario, scenario_names

# The default config's seeds (sequences, then online runs).
DEFAULT_SEEDS = {"darklab": 11, "office_loop": 14, "kitchen_loop": 21, "dark_hall": 22}


def stop_pose(robot: VirtualRobot) -> tuple[np.ndarray, int]:
    """Camera-to-world pose halfway through the first stop, and its frame index."""
    positions = robot.trajectory.positions[:, :2]
    still = np.flatnonzero(np.linalg.norm(np.diff(positions, axis=0), axis=1) < 1e-6)
    if not len(still):
        raise ValueError(f"{robot.scenario.name}: the path has no inspection stop")
    mid = int(still[len(still) // 2])
    return robot.trajectory.matrices[mid].copy(), mid


def wall_distance(robot: VirtualRobot, pose: np.ndarray) -> float:
    """Distance along the view direction (on the floor) to the first wall the centre ray hits."""
    forward = pose[:3, 2].copy()
    forward[2] = 0.0
    forward /= np.linalg.norm(forward)
    origin = pose[:3, 3]
    for step in np.arange(0.05, 10.0, 0.005):
        if not robot.scenario.scene.inside_free_space(origin + step * forward, clearance=0.0):
            return float(step)
    raise ValueError("no wall within 10 m in the view direction")


def probe(scenario: str, seed: int, distances: list[float], levels: list[float]) -> list[str]:
    robot = VirtualRobot(build_scenario(scenario, seed), seed, stereo=False)
    pose, frame = stop_pose(robot)
    here = wall_distance(robot, pose)
    forward = pose[:3, 2].copy()
    forward[2] = 0.0
    forward /= np.linalg.norm(forward)
    orb = cv2.ORB_create(nfeatures=1000, scaleFactor=1.2, nlevels=8, fastThreshold=8)
    lines = [f"{scenario} (seed {seed}): stop at frame {frame}, {here:.2f} m from the wall"]
    for distance in distances:
        moved = pose.copy()
        moved[:3, 3] = pose[:3, 3] - forward * (distance - here)
        ambient, light = render_views(robot.renderer, moved, False, robot.rig)[0]
        cells = []
        for level in levels:
            dn = capture_dn(ambient, light, level, robot.sensor, noise_rng(seed, frame, level, 0))
            image = decode(dn, robot.sensor)
            clipped = float((image >= 0.999).any(axis=-1).mean())
            keypoints = len(orb.detect(linear_to_gray8(image[None])[0], None))
            cells.append(f"{level:4.2f}: clip {clipped:4.2f} kp {keypoints:4d}")
        lines.append(f"  {distance:4.2f} m | " + " | ".join(cells))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", choices=scenario_names(),
                        help="scenario with an inspection stop (repeatable; default: darklab)")
    parser.add_argument("--seed", type=int, default=None,
                        help="scenario seed (default: the default config's)")
    parser.add_argument("--distances", type=float, nargs="+",
                        default=[0.8, 0.9, 1.0, 1.1, 1.2, 1.4])
    parser.add_argument("--levels", type=float, nargs="+", default=[0.15, 0.25, 0.5, 1.0])
    args = parser.parse_args(argv)
    for scenario in args.scenario or ["darklab"]:
        seed = args.seed if args.seed is not None else DEFAULT_SEEDS.get(scenario, 0)
        print("\n".join(probe(scenario, seed, args.distances, args.levels)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
