"""Writing what the virtual robot records, in the formats a real robot's data would have:
ROS 2 MCAP bags of sequences, DNG stills of static scenes (plus EXR ground truth) and
MIT Multi-Illumination-style EXR pairs. Static and MIT outputs are whole directories that
appear atomically (written into a temporary sibling, then renamed).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lightning_pipe.atomic import atomic_path
from lightning_pipe.formats.dng import write_dng
from lightning_pipe.formats.encodings import bayer_encoding
from lightning_pipe.formats.exr import write_exr
from lightning_pipe.formats.rosbag import SequenceBagWriter, Topics
from lightning_pipe.params import defaults
from lightning_pipe.sensor import SensorModel
from lightning_pipe.sim.procedural import (
    StillSource,
    ambient_share,
    share_summary,
    still_views,
)
from lightning_pipe.sim.robot import VirtualRobot, capture_dn, noise_rng
from lightning_pipe.stills import building_of

log = logging.getLogger(__name__)

STATIC_LEVELS: tuple[float, ...] = tuple(float(v) for v in defaults("static")["levels"])
# The camera's defaults are the config schema's ``sim`` block; stereo is the recording's.
_SIM = defaults("sim")


class LevelCountError(ValueError):
    """A per-frame level list that does not cover the run frame for frame. The run's length
    is only known here: ``frames`` caps the path, and a seed's path may end sooner."""


@dataclass(frozen=True)
class SequenceSettings:
    width: int = _SIM["width"]
    height: int = _SIM["height"]
    focal_px: float | None = None     # None: 0.75 * width (the schema's 240 px at 320 px)
    stereo: bool = defaults("recording")["stereo"]
    baseline_m: float = _SIM["baseline_m"]
    noise: bool = _SIM["noise"]
    frames: int | None = None         # None: the whole path
    sensor: SensorModel = field(default_factory=SensorModel)
    topics: Topics = field(default_factory=Topics)


def write_sequence(path: str | Path, scenario: str, seed: int, level: float | Sequence[float],
                   settings: SequenceSettings = SequenceSettings()) -> dict[str, Any]:  # noqa: B008
    """Record scenario ``scenario`` (variant ``seed``) at light ``level`` into an MCAP bag at
    ``path``: one level for the whole run, or one per frame (replaying a schedule on the
    real camera: "OIS (captured)"). Same seed: same scene and path at any level; the sensor
    noise of frame t at level k is that of a fixed-level recording at k. Returns a summary
    (frames, length, duration)."""
    robot = VirtualRobot(scenario, seed, width=settings.width, height=settings.height,
                         focal_px=settings.focal_px, stereo=settings.stereo,
                         baseline_m=settings.baseline_m, sensor=settings.sensor,
                         noise=settings.noise)
    n = len(robot) if settings.frames is None else min(settings.frames, len(robot))
    per_frame = np.broadcast_to(np.asarray(level, np.float64), (n,)) if np.ndim(level) == 0 \
        else np.asarray(level, np.float64)
    if per_frame.shape != (n,):
        raise LevelCountError(f"has {len(per_frame)} levels, the run {n} frames")
    sensor = settings.sensor
    with SequenceBagWriter(path, robot.calibration, sensor, topics=settings.topics,
                           stereo=settings.stereo,
                           encoding=bayer_encoding(sensor.cfa, 16)) as bag:
        label = "schedule" if np.ndim(level) else f"{float(np.asarray(level)):.2f}"
        for i in tqdm(range(n), desc=f"simulate {scenario} @ {label}", unit="frame",
                      leave=False):
            level_i = float(per_frame[i])
            stamp = int(robot.trajectory.stamps_ns[i])
            views = robot.views(i)
            mosaics = [capture_dn(a, s, level_i, sensor,
                                  noise_rng(robot.noise_seed, i, level_i, cam)
                                  if settings.noise else None)
                       for cam, (a, s) in enumerate(views)]
            bag.write_frame(stamp, mosaics[0], mosaics[1] if settings.stereo else None, level_i)
            bag.write_pose(stamp, robot.trajectory.pose7[i])
    positions = robot.trajectory.positions[:n]
    summary = {"scenario": scenario, "seed": seed, "level": float(per_frame.mean()), "frames": n,
               "length_m": float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()),
               "duration_s": (n - 1) / robot.scenario.path.rate_hz}
    log.info("%s: %d frames of %s (seed %d) at mean level %.2f, %.1f m", path, n, scenario,
             seed, summary["level"], summary["length_m"])
    return summary


@dataclass(frozen=True)
class StillSettings:
    width: int = 160
    height: int = 120
    # Procedural rooms (default) and/or viewpoints in the listed buildings, light balanced
    # to a wide ambient-share range (lightning_pipe.sim.procedural).
    source: StillSource = field(default_factory=StillSource)


def _share_record(shares: list[float], what: str) -> dict[str, float]:
    """Log and return the ambient-share distribution of the 50 % capture (the spread the
    relighting model must learn: > 3 decades of ambient-to-onboard ratio)."""
    summary = share_summary(shares)
    log.info("%s: ambient share at 50 %%: min %.4f, p5 %.4f, median %.3f, p95 %.3f, max %.3f; "
             "%.0f %% below 1 %%, %.0f %% above 95 %%; %.1f decades of A/(kS)", what,
             summary["p0"], summary["p5"], summary["p50"], summary["p95"], summary["p100"],
             100 * summary["below_1pct"], 100 * summary["above_95pct"], summary["decades"])
    return summary


def write_static(out_dir: str | Path, count: int, seed: int,
                 levels: Sequence[float] = STATIC_LEVELS,
                 settings: StillSettings = StillSettings(),  # noqa: B008
                 sensor: SensorModel | None = None) -> dict[str, Any]:
    """Static scenes: ``{scene}/level_LLL.dng`` per level, ``ambient.exr`` and ``light.exr``
    (A and S in the linear unit, full resolution), and ``manifest.json``; the whole
    directory appears atomically."""
    sensor = sensor or SensorModel()
    scenes: list[str] = []
    with atomic_path(out_dir, record="manifest.json") as tmp:
        tmp.mkdir(parents=True)
        views = still_views(count, seed, settings.width, settings.height, "static",
                            settings.source)
        shares: list[float] = []
        for j, (scene, ambient, light) in enumerate(tqdm(views, total=count,
                                                         desc="static scenes", leave=False)):
            folder = tmp / scene
            folder.mkdir()
            for level in levels:
                rng = noise_rng(seed, 100_000 + j, level)
                dn = capture_dn(ambient, light, level, sensor, rng)
                write_dng(folder / f"level_{round(level * 100):03d}.dng", dn, sensor)
            write_exr(folder / "ambient.exr", ambient)
            write_exr(folder / "light.exr", light)
            scenes.append(scene)
            shares.append(ambient_share(ambient, light, 0.5))
        manifest = {"scenes": scenes, "levels": [float(v) for v in levels],
                    "height": settings.height, "width": settings.width,
                    "source": "lightning_pipe.sim", "seed": int(seed),
                    "sensor": sensor.to_json(),
                    "buildings": sorted({building_of(s) for s in scenes}),
                    "ambient_share_50": dict(zip(scenes, shares, strict=True)),
                    "ambient_share_50_summary": _share_record(shares, str(out_dir))}
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1))
    log.info("%s: %d static scenes at %s", out_dir, len(scenes), list(levels))
    return manifest


def mit_size(mip: int) -> tuple[int, int]:
    """(height, width) of the MIT Multi-Illumination images at mip level ``mip``."""
    return 4000 // 2**mip, 6000 // 2**mip


def write_mit(out_dir: str | Path, count: int, seed: int, mip: int = 5,
              settings: StillSettings | None = None) -> list[str]:
    """MIT layout pairs: ``{scene}/dir_0_mip{m}.exr`` (ambient only) and ``dir_2_mip{m}.exr``
    (ambient plus the co-located light at full power), linear HDR float (unclipped, no
    sensor noise, like the dataset's merged exposures). The directory appears atomically."""
    if settings is None:
        h, w = mit_size(mip)
        settings = StillSettings(width=w, height=h)
    scenes: list[str] = []
    with atomic_path(out_dir, record="manifest.json") as tmp:
        tmp.mkdir(parents=True)
        views = still_views(count, seed, settings.width, settings.height, "mit",
                            settings.source)
        shares: list[float] = []
        for scene, ambient, light in tqdm(views, total=count, desc="MIT pairs", leave=False):
            folder = tmp / scene
            folder.mkdir()
            write_exr(folder / f"dir_0_mip{mip}.exr", ambient)
            write_exr(folder / f"dir_2_mip{mip}.exr", ambient + light)
            scenes.append(scene)
            shares.append(ambient_share(ambient, light, 0.5))
        # Not read by ingest-mit (it lists the scene folders); provenance and the share spread.
        (tmp / "manifest.json").write_text(json.dumps(
            {"scenes": scenes, "source": "lightning_pipe.sim", "seed": int(seed),
             "buildings": sorted({building_of(s) for s in scenes}),
             "ambient_share_50_summary": _share_record(shares, str(out_dir))}, indent=1))
    log.info("%s: %d MIT-layout pairs (mip %d, %dx%d)", out_dir, len(scenes), mip,
             settings.width, settings.height)
    return scenes
