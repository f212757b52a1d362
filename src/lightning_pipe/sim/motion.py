"""Robot paths: smooth walking-speed trajectories through waypoints, sampled at 10 Hz.

Waypoints on the floor are rounded with Chaikin corner cutting (the curve stays inside
the control polygon, so it cannot swing into a wall), parametrised by arc length, given a
speed that slows in turns, and sampled in time. The camera rides at a fixed height with
the small pitch/roll/height bob of a legged robot's gait. Poses are camera-to-world in
the OpenCV optical frame (x right, y down, z forward) with world z up.

A path may hold inspection stops: the robot slows to a halt at the path point nearest a
floor point, turns to face a target (a display, a gauge), holds still and turns back before
walking on. That is what a patrol robot does in front of what it inspects, and the one
place where a fixed camera sees the same glossy surface frontally for seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

START_STAMP_NS = 1_700_000_000_000_000_000  # a fixed, plausible epoch for recordings
FRAME_RATE_HZ = 10.0  # the virtual robot's camera rate (its paths are sampled at it)


@dataclass(frozen=True)
class Stop:
    """An inspection stop: halt at the path point nearest ``at`` (x, y), turn over
    ``turn_s`` to face ``look_at`` (x, y), hold still for ``hold_s``, turn back, walk on."""

    at: tuple[float, float]
    look_at: tuple[float, float]
    hold_s: float
    turn_s: float = 1.0
    brake_m: float = 0.5             # the speed falls as sqrt(distance) within this of the stop

    def __post_init__(self) -> None:
        if self.hold_s < 0 or self.turn_s <= 0 or self.brake_m <= 0:
            raise ValueError("a stop needs hold_s >= 0, turn_s > 0 and brake_m > 0")

    @property
    def duration_s(self) -> float:
        return 2 * self.turn_s + self.hold_s

    def facing(self, elapsed_s: np.ndarray) -> np.ndarray:
        """How far the robot has turned toward the target (0 walking, 1 facing it) at
        ``elapsed_s`` since it halted: half-cosine turns either side of the hold."""
        t = np.asarray(elapsed_s, dtype=np.float64)
        up = np.clip(t / self.turn_s, 0.0, 1.0)
        down = np.clip((self.duration_s - t) / self.turn_s, 0.0, 1.0)
        return 0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down))


@dataclass(frozen=True)
class PathSpec:
    """How the robot walks: floor waypoints (x, y) in metres and the gait parameters."""

    waypoints: tuple[tuple[float, float], ...]
    cruise_mps: float = 0.8
    min_mps: float = 0.5
    max_mps: float = 1.2
    turn_slowdown_m: float = 0.6     # v = cruise / (1 + turn_slowdown * |curvature|)
    height_m: float = 0.8
    pitch_deg: float = -4.0          # negative looks down
    bob_height_m: float = 0.008
    bob_pitch_deg: float = 0.6
    bob_roll_deg: float = 0.8
    gait_hz: float = 1.6
    sway_yaw_deg: float = 1.5
    sway_hz: float = 0.3
    heading_smooth_m: float = 0.25   # extra smoothing of the heading along the path
    rate_hz: float = FRAME_RATE_HZ
    stops: tuple[Stop, ...] = ()

    def __post_init__(self) -> None:
        if len(self.waypoints) < 2:
            raise ValueError("a path needs at least two waypoints")
        if not 0 < self.min_mps <= self.cruise_mps <= self.max_mps:
            raise ValueError("need 0 < min_mps <= cruise_mps <= max_mps")
        if self.rate_hz <= 0:
            raise ValueError("rate_hz must be positive")


@dataclass(frozen=True)
class Trajectory:
    """Sampled poses: stamps (N,) ns, cam-to-world (N, 4, 4), TUM pose7 (N, 7)."""

    stamps_ns: np.ndarray
    matrices: np.ndarray
    pose7: np.ndarray

    def __len__(self) -> int:
        return len(self.stamps_ns)

    @property
    def positions(self) -> np.ndarray:
        return self.matrices[:, :3, 3]

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())


def chaikin(points: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Corner-cut an open polyline (end points kept); converges to a quadratic B-spline."""
    p = np.asarray(points, dtype=np.float64)
    for _ in range(iterations):
        q = 0.75 * p[:-1] + 0.25 * p[1:]
        r = 0.25 * p[:-1] + 0.75 * p[1:]
        mid = np.empty((2 * len(q), 2))
        mid[0::2], mid[1::2] = q, r
        p = np.vstack([p[:1], mid, p[-1:]])
    return p


def _resample(polyline: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    grid = np.arange(0.0, s[-1], step_m)
    grid = np.append(grid, s[-1]) if s[-1] - grid[-1] > 1e-9 else grid
    xy = np.stack([np.interp(grid, s, polyline[:, i]) for i in range(2)], axis=1)
    return grid, xy


def look_rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """(N, 3, 3) camera-to-world rotations: optical z along (yaw, pitch), x right
    (horizontal before roll), y down; world z up. Angles in radians, pitch up positive."""
    cy_, sy_ = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    forward = np.stack([cy_ * cp, sy_ * cp, sp], axis=-1)
    right = np.stack([sy_, -cy_, np.zeros_like(yaw)], axis=-1)
    down = np.cross(forward, right)
    base = np.stack([right, down, forward], axis=-1)  # columns x, y, z
    cr, sr = np.cos(roll), np.sin(roll)
    spin = np.zeros((len(yaw), 3, 3))
    spin[:, 0, 0], spin[:, 0, 1], spin[:, 1, 0], spin[:, 1, 1] = cr, -sr, sr, cr
    spin[:, 2, 2] = 1.0
    return base @ spin


def matrices_to_pose7(matrices: np.ndarray) -> np.ndarray:
    """(N, 4, 4) -> (N, 7) tx ty tz qx qy qz qw with sign-continuous quaternions."""
    quat = Rotation.from_matrix(matrices[:, :3, :3]).as_quat()  # x, y, z, w
    for i in range(1, len(quat)):
        if np.dot(quat[i], quat[i - 1]) < 0:
            quat[i] = -quat[i]
    return np.concatenate([matrices[:, :3, 3], quat], axis=1)


def pose7_to_matrix(pose7: Sequence[float]) -> np.ndarray:
    """(7,) TUM pose -> (4, 4) camera-to-world."""
    p = np.asarray(pose7, dtype=np.float64)
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(p[3:]).as_matrix()
    out[:3, 3] = p[:3]
    return out


def walk(spec: PathSpec, rng: np.random.Generator) -> Trajectory:
    """Sample the robot's camera trajectory along ``spec`` (gait phases from ``rng``)."""
    step = 0.005
    s, xy = _resample(chaikin(np.asarray(spec.waypoints, dtype=np.float64)), step)
    tangent = np.gradient(xy, axis=0)
    heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
    heading = gaussian_filter1d(heading, spec.heading_smooth_m / step, mode="nearest")
    curvature = np.abs(np.gradient(heading, s))
    curvature = gaussian_filter1d(curvature, 0.3 / step, mode="nearest")
    speed = np.clip(spec.cruise_mps / (1.0 + spec.turn_slowdown_m * curvature),
                    spec.min_mps, spec.max_mps)
    stop_at = [int(np.argmin(np.linalg.norm(xy - np.asarray(stop.at), axis=1)))
               for stop in spec.stops]
    for stop, i in zip(spec.stops, stop_at, strict=True):
        brake = np.sqrt(np.clip(np.abs(s - s[i]) / stop.brake_m, 0.0, 1.0))
        speed = speed * np.maximum(brake, 0.15)
    elapsed = np.concatenate([[0.0], np.cumsum(np.diff(s) * 2 / (speed[1:] + speed[:-1]))])
    knots_t, knots_s = elapsed, s
    halts: list[tuple[float, Stop, int]] = []
    for stop, i in sorted(zip(spec.stops, stop_at, strict=True), key=lambda p: p[1]):
        # A stop is a pause in time at one arc length: the same s at two knot times.
        shift = sum(h[1].duration_s for h in halts)
        halts.append((float(elapsed[i]) + shift, stop, i))
    for _, stop, i in reversed(halts):  # later stops first: earlier indices stay valid
        j = int(np.searchsorted(knots_s, s[i], side="right"))
        knots_t = np.concatenate([knots_t[:j], [knots_t[j - 1] + stop.duration_s],
                                  knots_t[j:] + stop.duration_s])
        knots_s = np.concatenate([knots_s[:j], [s[i]], knots_s[j:]])
    times = np.arange(0.0, knots_t[-1], 1.0 / spec.rate_hz)
    s_t = np.interp(times, knots_t, knots_s)
    x, y = np.interp(s_t, s, xy[:, 0]), np.interp(s_t, s, xy[:, 1])
    yaw = np.interp(s_t, s, heading)
    walking = np.ones_like(times)
    for t_halt, stop, i in halts:
        face = stop.facing(times - t_halt)
        target = np.arctan2(stop.look_at[1] - xy[i, 1], stop.look_at[0] - xy[i, 0])
        turn = (target - heading[i] + np.pi) % (2 * np.pi) - np.pi
        yaw = yaw + face * turn
        walking = walking * (1.0 - face)

    phase_gait, phase_sway = rng.uniform(0, 2 * np.pi, size=2)
    gait = np.sin(2 * np.pi * spec.gait_hz * times + phase_gait)
    gait2 = np.sin(2 * np.pi * spec.gait_hz * 0.5 * times + phase_gait + 1.0)
    sway = np.sin(2 * np.pi * spec.sway_hz * times + phase_sway)
    if spec.stops:  # a robot standing still neither bobs nor sways
        gait, gait2, sway = gait * walking, gait2 * walking, sway * walking
    z = spec.height_m + spec.bob_height_m * gait
    yaw = yaw + np.radians(spec.sway_yaw_deg) * sway
    pitch = np.radians(spec.pitch_deg) + np.radians(spec.bob_pitch_deg) * gait
    roll = np.radians(spec.bob_roll_deg) * gait2

    matrices = np.tile(np.eye(4), (len(times), 1, 1))
    matrices[:, :3, :3] = look_rotation(yaw, pitch, roll)
    matrices[:, :3, 3] = np.stack([x, y, z], axis=1)
    stamps = START_STAMP_NS + np.arange(len(times), dtype=np.int64) * round(1e9 / spec.rate_hz)
    return Trajectory(stamps, matrices, matrices_to_pose7(matrices))
