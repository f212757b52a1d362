"""Closed-loop runs in the virtual robot, recorded like a real robot run, and their figure.

The policy commands the light every ``decision_interval`` frames (1 Hz at the simulator's
10 Hz) from the frame the camera just took, decoded the way a robot decodes it (the RAW
mosaic through ingest's demosaic and black/white scaling, as ``VirtualRobot`` returns it);
the simulator renders the next frames at the commanded level (``VirtualRobot.step``). Every frame goes into an MCAP bag exactly as a recording
would (``SequenceBagWriter``: Bayer images, CameraInfo, ground-truth pose, light level), so
the workflow ingests and evaluates it like any other recording. The same path is run at a
fixed level for the baselines. A level trace CSV and a few small frames (for the figure)
are written alongside.
"""

from __future__ import annotations

import csv
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from tqdm import tqdm

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import ConfigError, InputError, read_text_input
from lightning_pipe.imaging import linear_to_rgb8
from lightning_pipe.levels import level_index_of
from lightning_pipe.policy.params import PolicyParams
from lightning_pipe.policy.preprocess import ImageProblem, policy_input
from lightning_pipe.policy.rollout import HeldCommand
from lightning_pipe.power import PowerModel
from lightning_pipe.sim.writers import SequenceSettings

log = logging.getLogger(__name__)

TRACE_COLUMNS = ("frame_index", "timestamp_ns", "time_s", "level", "level_index", "decided")
THUMBNAIL_WIDTH = 160
MAX_THUMBNAILS = 64


@dataclass(frozen=True)
class OnlineRun:
    """One online path: a scenario kept out of training, its variant seed, and the
    simulator's recording settings (the same ``SequenceSettings`` as ``simulate-sequence``,
    so an online bag matches the offline recordings: size, stereo, sensor, topics)."""

    scenario: str
    seed: int = 0
    settings: SequenceSettings = field(default_factory=SequenceSettings)

    @classmethod
    def from_args(cls, scenario: str, seed: int, sim_params: Mapping[str, Any]) -> OnlineRun:
        from lightning_pipe.sim.params import check_scenario, sequence_settings

        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError("--seed", f"must be an integer >= 0, got {seed!r}")
        if not isinstance(sim_params, Mapping):
            raise ConfigError("--sim-params", f"must be a JSON object, got {sim_params!r}")
        return cls(check_scenario(scenario), seed, sequence_settings(sim_params))


class ThumbnailReservoir:
    """Small frames at decision times, evenly thinned so memory stays bounded on any run."""

    def __init__(self, capacity: int = MAX_THUMBNAILS):
        self.capacity = max(2, capacity)
        self.keep_every = 1
        self._offered = 0
        self.items: list[tuple[int, float, float, np.ndarray]] = []

    def offer(self, frame_index: int, time_s: float, level: float, image_linear: np.ndarray
              ) -> None:
        if self._offered % self.keep_every == 0:
            h, w = image_linear.shape[:2]
            size = (THUMBNAIL_WIDTH, max(1, round(h * THUMBNAIL_WIDTH / w)))
            thumb = linear_to_rgb8(policy_input(image_linear, *size))
            self.items.append((frame_index, time_s, level, thumb))
            if len(self.items) >= self.capacity:
                self.items = self.items[::2]
                self.keep_every *= 2
        self._offered += 1

    def save(self, path: str | Path) -> None:
        if not self.items:
            raise ValueError("no thumbnails to save")
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, frame_index=np.array([i[0] for i in self.items], np.int64),
                     time_s=np.array([i[1] for i in self.items], np.float64),
                     level=np.array([i[2] for i in self.items], np.float32),
                     image=np.stack([i[3] for i in self.items]))


class TraceWriter:
    """The level trace CSV, written row by row; the file appears whole on clean close."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._ctx = atomic_path(self.path)
        self._file: TextIO | None = None
        self.rows = 0

    def __enter__(self) -> TraceWriter:
        tmp = self._ctx.__enter__()
        self._file = open(tmp, "w", newline="")  # noqa: SIM115 - closed in __exit__
        self._writer = csv.writer(self._file)
        self._writer.writerow(TRACE_COLUMNS)
        return self

    def append(self, frame: int, stamp_ns: int, time_s: float, level: float, index: int,
               decided: bool) -> None:
        self._writer.writerow([frame, stamp_ns, f"{time_s:.6f}", f"{level:.4f}", index,
                               int(decided)])
        self.rows += 1

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self._file is not None
        self._file.close()
        self._ctx.__exit__(exc_type, exc, tb)


def read_trace(path: str | Path) -> dict[str, np.ndarray]:
    """A level trace CSV (``rollout-online`` output), checked."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "level trace does not exist")
    text = read_text_input(path)
    rows = list(csv.DictReader(text.splitlines()))
    if not rows or any(c not in rows[0] for c in TRACE_COLUMNS):
        raise InputError(path, f"not a level trace: needs columns {list(TRACE_COLUMNS)}")
    try:
        out = {c: np.array([float(r[c]) for r in rows]) for c in ("time_s", "level")}
    except (TypeError, ValueError) as exc:      # TypeError: a short row's missing cell
        raise InputError(path, f"not a number ({exc})") from exc
    if not np.all(np.isfinite(out["level"])) or not np.all(np.isfinite(out["time_s"])):
        raise InputError(path, "trace holds NaN or infinite values")
    return out


def figure_from_files(output: str | Path, traces: Mapping[str, Path], insets: str | Path | None,
                      count: int = 3, title: str = "") -> Path:
    """Fig. 5 from ``rollout-online`` outputs: level traces and the ILC run's thumbnails."""
    from lightning_pipe.policy.figure import pick_insets, plot_level_traces

    series = {name: read_trace(p) for name, p in traces.items()}
    chosen: list[tuple[float, np.ndarray]] = []
    if insets is not None:
        path = Path(insets)
        try:
            with np.load(path, allow_pickle=False) as npz:
                thumbs = {k: npz[k] for k in ("time_s", "level", "image")}
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(path, f"not an insets file from rollout-online ({exc})") from exc
        chosen = [(float(thumbs["time_s"][i]), thumbs["image"][i])
                  for i in pick_insets(thumbs["level"], count)]
    return plot_level_traces(output, {n: (s["time_s"], s["level"]) for n, s in series.items()},
                             chosen, title)


def make_robot(run: OnlineRun):
    """The simulator's closed-loop robot, built exactly as ``simulate-sequence`` builds it."""
    from lightning_pipe.sim.robot import VirtualRobot

    st = run.settings
    return VirtualRobot(run.scenario, run.seed, width=st.width, height=st.height,
                        focal_px=st.focal_px, stereo=st.stereo, baseline_m=st.baseline_m,
                        sensor=st.sensor, noise=st.noise)


def run_online(run: OnlineRun, params: PolicyParams, controller, fixed_level: float | None,
               bag_path: str | Path, trace_path: str | Path,
               insets_path: str | Path | None = None, robot=None,
               power: Mapping[str, float] | None = None) -> dict[str, Any]:
    """Drive the robot for one run; write the bag, the trace and (optionally) thumbnails.

    Exactly one of ``controller`` (ILC) and ``fixed_level`` (a baseline) is given. Returns
    a summary (frames, decisions, mean light %, power W with ``power`` = {slope, intercept},
    default the paper's LED).
    """
    from lightning_pipe.formats.encodings import bayer_encoding
    from lightning_pipe.formats.rosbag import SequenceBagWriter

    if (controller is None) == (fixed_level is None):
        raise ConfigError("--model/--fixed-level", "give exactly one")
    levels = np.asarray(params.levels, dtype=np.float32)
    power_model = PowerModel.from_mapping(power)
    if fixed_level is not None:
        start = level_index_of(fixed_level, levels, key="--fixed-level")
        hold = HeldCommand(start, params.decision_interval, params.actuation_delay)
    else:
        hold = HeldCommand(params.level_index(params.initial_level), params.decision_interval,
                           params.actuation_delay)
    robot = robot if robot is not None else make_robot(run)
    sensor = robot.sensor
    limit = run.settings.frames
    total = len(robot) if limit is None else min(limit, len(robot))
    thumbs = ThumbnailReservoir()
    first_stamp: int | None = None
    index_counts = np.zeros(len(levels), dtype=np.int64)
    decisions = 0
    with SequenceBagWriter(bag_path, robot.calibration, sensor, topics=run.settings.topics,
                           stereo=robot.stereo, encoding=bayer_encoding(sensor.cfa, 16)) as bag, \
            TraceWriter(trace_path) as trace, \
            tqdm(total=total, desc=f"online {run.scenario}", unit="frame", leave=False) as bar:
        t = 0
        while not robot.done and t < total:
            index = hold.level_at(t)
            frame = robot.step(float(levels[index]))
            stamp = int(frame.stamp_ns)
            first_stamp = stamp if first_stamp is None else first_stamp
            bag.write_frame(stamp, frame.mosaic, frame.mosaic_right, level=float(levels[index]))
            bag.write_pose(stamp, frame.pose)
            time_s = (stamp - first_stamp) * 1e-9
            decided = hold.is_decision(t) and controller is not None
            if hold.is_decision(t):
                image = frame.image  # the mosaic decoded as ingest decodes a recording
                if controller is not None:
                    try:
                        hold.command(t, controller.decide(image, float(levels[index])))
                    except ImageProblem as exc:
                        raise InputError(str(bag_path), f"frame {t}: {exc}") from exc
                thumbs.offer(t, time_s, float(levels[index]), image)
            trace.append(t, stamp, time_s, float(levels[index]), int(index), decided)
            index_counts[index] += 1
            decisions += int(decided)
            t += 1
            bar.update(1)
        if t == 0:
            raise InputError(str(bag_path), "the robot produced no frames")
    if insets_path is not None:
        thumbs.save(insets_path)
    mean = float(index_counts @ levels) / t
    summary = {"scenario": run.scenario, "seed": run.seed, "frames": t,
               "controller": "ilc" if controller is not None else f"fixed:{fixed_level}",
               "decisions": decisions, "decision_interval": params.decision_interval,
               "mean_light_percent": 100.0 * mean,
               "power_w": power_model.mean_watts(mean)}
    log.info("%s (seed %d): %d frames, %s, mean light %.1f %%, %.2f W", run.scenario, run.seed,
             t, summary["controller"], summary["mean_light_percent"], summary["power_w"])
    return summary
