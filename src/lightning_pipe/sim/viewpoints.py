"""Random still viewpoints for the static scenes and MIT-style pairs.

Two ways to place the camera (``static.viewpoints`` / ``mit.viewpoints``):

- ``surface``: like a person photographing a room for a relighting dataset, a viewpoint
  looks at a chosen surface from 0.5-2.5 m: preferably a textured or reflective one
  (posters, boards, furniture, metal, glazed tiles), sometimes a plain wall or the floor.
  Candidates inside furniture, outside the rooms, too close to anything, or whose target
  is hidden are rejected.
- ``robot``: where the robot's own camera would be: at the height and pitch of the
  sequences' paths, looking level along the room (in a scenario building, a pose of that
  building's own path, jittered). The onboard LED then lights what the robot would see at
  the distances it would see it, which is what a still with the robot's fixed exposure
  needs (``photometry: calibrated``; README, CLID).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightning_pipe.sim.motion import look_rotation
from lightning_pipe.sim.raycast import PinholeCamera, cast
from lightning_pipe.sim.scene import PLANE_AXES, Scene

PROBE = PinholeCamera.scaled(40, 30)  # low-resolution probe for the clearance check
MIN_DEPTH_M = 0.3
VIEWPOINTS = ("surface", "robot")


@dataclass(frozen=True)
class ViewSampling:
    distance_m: tuple[float, float] = (0.5, 2.5)
    height_m: tuple[float, float] = (0.35, 1.7)
    max_off_normal_deg: float = 55.0
    max_roll_deg: float = 6.0
    attempts: int = 200


def surface_weights(scene: Scene) -> np.ndarray:
    """How likely each quad is to be photographed: textured and glossy surfaces first."""
    weights = np.zeros(len(scene.quads))
    for i, q in enumerate(scene.quads):
        mat = scene.materials[q.material]
        if mat.emissive:
            continue
        base = 1.0
        if mat.reflective or mat.mapping == "fit" or mat.texture not in ("paint", "ceiling"):
            base = 4.0
        if q.axis == 2:
            base *= 0.3 if q.facing > 0 else 0.05  # floors sometimes, ceilings rarely
        weights[i] = base * min(q.area, 6.0) ** 0.5
    return weights / weights.sum()


def sample_viewpoint(scene: Scene, rng: np.random.Generator,
                     sampling: ViewSampling = ViewSampling()) -> np.ndarray:  # noqa: B008
    """A camera-to-world pose (4x4) looking at a randomly chosen surface of ``scene``."""
    weights = surface_weights(scene)
    for _ in range(sampling.attempts):
        qi = int(rng.choice(len(weights), p=weights))
        pose = _try_view(scene, qi, rng, sampling)
        if pose is not None:
            return pose
    raise RuntimeError(f"scene {scene.name}: no valid viewpoint in {sampling.attempts} tries")


def _try_view(scene: Scene, qi: int, rng: np.random.Generator,
              sampling: ViewSampling) -> np.ndarray | None:
    q = scene.quads[qi]
    ua, va = PLANE_AXES[q.axis]
    target = np.zeros(3)
    target[q.axis] = q.coord
    target[ua] = rng.uniform(q.lo[0] + 0.15 * (q.hi[0] - q.lo[0]), q.hi[0] - 0.15 * (q.hi[0] - q.lo[0]))
    target[va] = rng.uniform(q.lo[1] + 0.15 * (q.hi[1] - q.lo[1]), q.hi[1] - 0.15 * (q.hi[1] - q.lo[1]))
    # A direction in the front half-space, within max_off_normal of the normal.
    normal = q.normal
    for _ in range(10):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if np.dot(d, normal) >= np.cos(np.radians(sampling.max_off_normal_deg)):
            break
    else:
        d = normal
    eye = target + rng.uniform(*sampling.distance_m) * d
    if not sampling.height_m[0] <= eye[2] <= sampling.height_m[1]:
        return None
    if not scene.inside_free_space(eye, clearance=0.25):
        return None
    look = target - eye
    look += rng.normal(0.0, 0.08, size=3) * np.linalg.norm(look)  # target near the centre
    yaw = np.arctan2(look[1], look[0])
    pitch = np.arcsin(np.clip(look[2] / np.linalg.norm(look), -1, 1))
    roll = np.radians(rng.uniform(-sampling.max_roll_deg, sampling.max_roll_deg))
    pose = np.eye(4)
    pose[:3, :3] = look_rotation(np.array([yaw]), np.array([pitch]), np.array([roll]))[0]
    pose[:3, 3] = eye
    rays = PROBE.rays() @ pose[:3, :3].T
    hit, depth = cast(scene, PROBE, rays, pose[:3, :3], eye)
    if (hit < 0).any() or depth.min() < MIN_DEPTH_M:
        return None
    centre = hit[PROBE.height // 2 - 3:PROBE.height // 2 + 3, PROBE.width // 2 - 3:PROBE.width // 2 + 3]
    if not (centre == qi).any():  # the target must not be hidden behind something
        return None
    return pose


@dataclass(frozen=True)
class RobotSampling:
    """The robot camera's pose distribution. The scenarios' paths (motion.PathSpec) hold
    the camera 0.75-0.95 m high, pitched 4 degrees down, with a little roll from the gait;
    the sampled ranges are a little wider."""

    height_m: tuple[float, float] = (0.7, 1.0)
    pitch_deg: tuple[float, float] = (-9.0, 1.0)
    max_roll_deg: float = 1.5
    path_yaw_deg: float = 25.0     # jitter of a path pose's heading
    path_shift_m: float = 0.3      # and of its position, horizontally
    clearance_m: float = 0.25
    attempts: int = 200


def _clear_view(scene: Scene, pose: np.ndarray) -> bool:
    """Every probe ray hits something, nothing nearer than MIN_DEPTH_M."""
    rays = PROBE.rays() @ pose[:3, :3].T
    hit, depth = cast(scene, PROBE, rays, pose[:3, :3], pose[:3, 3])
    return not ((hit < 0).any() or depth.min() < MIN_DEPTH_M)


def _robot_pose(eye: np.ndarray, yaw: float, rng: np.random.Generator,
                sampling: RobotSampling) -> np.ndarray:
    pitch = np.radians(rng.uniform(*sampling.pitch_deg))
    roll = np.radians(rng.uniform(-sampling.max_roll_deg, sampling.max_roll_deg))
    pose = np.eye(4)
    pose[:3, :3] = look_rotation(np.array([yaw]), np.array([pitch]), np.array([roll]))[0]
    pose[:3, 3] = eye
    return pose


def sample_robot_viewpoint(scene: Scene, rng: np.random.Generator,
                           path: np.ndarray | None = None,
                           sampling: RobotSampling = RobotSampling()  # noqa: B008
                           ) -> np.ndarray:
    """A camera-to-world pose (4x4) where the robot's camera could be in ``scene``.

    With ``path`` (N, 4, 4), a pose of that trajectory with its heading and position
    jittered; without, a free point of a random zone at the robot's camera height, looking
    level in a random direction. Poses in solids or too close to anything are rejected.
    """
    for _ in range(sampling.attempts):
        if path is not None and len(path):
            base = path[int(rng.integers(len(path)))]
            eye = base[:3, 3].copy()
            eye[:2] += rng.uniform(-sampling.path_shift_m, sampling.path_shift_m, size=2)
            forward = base[:3, 2]
            yaw = float(np.arctan2(forward[1], forward[0])
                        + np.radians(rng.uniform(-sampling.path_yaw_deg, sampling.path_yaw_deg)))
        else:
            zone = scene.zones[int(rng.integers(len(scene.zones)))]
            lo, hi = np.asarray(zone.lo, dtype=float), np.asarray(zone.hi, dtype=float)
            eye = rng.uniform(lo, hi)
            eye[2] = lo[2] + rng.uniform(*sampling.height_m)
            yaw = float(rng.uniform(-np.pi, np.pi))
        if not scene.inside_free_space(eye, clearance=sampling.clearance_m):
            continue
        pose = _robot_pose(eye, yaw, rng, sampling)
        if _clear_view(scene, pose):
            return pose
    raise RuntimeError(f"scene {scene.name}: no valid robot viewpoint in {sampling.attempts} tries")
