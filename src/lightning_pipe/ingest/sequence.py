"""MCAP bag of a camera run -> frame table (``results/frames/{seq}/{rec}.parquet``) + gt.tum.

Two streaming passes over the bag. The first reads every message's stamps, sizes and
encodings, the poses, levels and CameraInfo, and decides everything — which frames have a
pose, their level, the sensor levels, the intrinsics — so that bad input is refused before
anything is written. The second decodes images one at a time and streams rows to the table,
so memory is bounded by one row group whatever the sequence length.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.atomic import atomic_path, refuse_overwriting_inputs
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.formats import ros2_msgs
from lightning_pipe.formats.demosaic import decode_linear
from lightning_pipe.formats.encodings import ENCODINGS, Encoding, lookup
from lightning_pipe.formats.rosbag import (
    SENSOR_METADATA_NAME,
    BagReader,
    PinholeCalibration,
    Topics,
    calibration_from_camera_info,
    image_pixels,
)
from lightning_pipe.frames import POSE_COLUMNS, frame_writer
from lightning_pipe.ingest.params import build_sensor, file_fingerprint
from lightning_pipe.params import (
    defaults,
    filled,
    get_bool,
    get_choice,
    get_number,
    sensor_overrides,
)
from lightning_pipe.sensor import SensorModel
from lightning_pipe.trajectory import write_tum

log = logging.getLogger(__name__)

IMAGE_TYPE = ros2_msgs.IMAGE[0]
CAMERA_INFO_TYPE = ros2_msgs.CAMERA_INFO[0]
POSE_TYPE = ros2_msgs.POSE_STAMPED[0]
LEVEL_TYPES = ("std_msgs/msg/Float32", "std_msgs/msg/Float64")

SEQUENCE_PARAMS = {"topics", "stereo", "sensor", "capture_level", "association_tolerance_ms",
                   "pose_association", "interpolation_max_gap_ms", "chunk_frames", "intrinsics"}
# Relative difference of config intrinsics and the bag's CameraInfo above which we warn.
INTRINSICS_RTOL = 1e-3
# stereo, association_tolerance_ms, topics and sensor are the config's ``recording`` keys
# (a sequence entry may override them): their defaults are the schema's. capture_level is
# one too, but absent means "the bag's level topic" (references), so it is never filled.
# The rest are no config keys (the workflow never passes them): knobs of a command run by
# hand, defaulted here.
_RECORDING = defaults("recording")
COMMAND_DEFAULTS: dict[str, Any] = {"pose_association": "nearest",
                                    "interpolation_max_gap_ms": 250.0, "chunk_frames": 16}


@dataclass(frozen=True)
class SequenceParams:
    """What ingest of one recording may be told (the recording's block of config.yaml)."""

    topics: Topics = field(default_factory=Topics)
    stereo: bool = _RECORDING["stereo"]  # ingest the right camera when the bag has one
    sensor: Mapping[str, float] = field(default_factory=dict)  # overrides the bag's record
    capture_level: float | None = None  # level when the bag has no level topic
    # pose association tolerance
    tolerance_ns: int = int(round(_RECORDING["association_tolerance_ms"] * 1e6))
    pose_association: str = COMMAND_DEFAULTS["pose_association"]  # or "interpolate"
    # interpolate only between poses this close
    max_gap_ns: int = int(round(COMMAND_DEFAULTS["interpolation_max_gap_ms"] * 1e6))
    chunk_frames: int = COMMAND_DEFAULTS["chunk_frames"]  # rows per row group = memory bound
    # The camera's pinhole intrinsics from config (fx, fy, cx, cy, distortion, baseline_m):
    # used when the bag has no CameraInfo (EuRoC/TUM conversions often have none).
    intrinsics: Mapping[str, Any] | None = None

    @classmethod
    def from_json(cls, params: Mapping[str, Any]) -> SequenceParams:
        unknown = sorted(set(params) - SEQUENCE_PARAMS)
        if unknown:
            raise ConfigError(unknown[0], f"unknown parameter; known: {sorted(SEQUENCE_PARAMS)}")
        params = {**COMMAND_DEFAULTS,
                  **filled("recording", params, skip=("capture_level", "references"))}
        return cls(
            topics=Topics.from_json(params.get("topics")),
            stereo=get_bool(params, "stereo"),
            sensor=sensor_overrides(params),
            capture_level=get_number(params, "capture_level", minimum=0.0, maximum=1.0,
                                     optional=True),
            tolerance_ns=int(round(get_number(params, "association_tolerance_ms",
                                              minimum=0.0) * 1e6)),
            pose_association=get_choice(params, "pose_association", ("nearest", "interpolate")),
            max_gap_ns=int(round(get_number(params, "interpolation_max_gap_ms",
                                            minimum=0.0, strict_min=True) * 1e6)),
            chunk_frames=get_number(params, "chunk_frames", minimum=1, integer=True),
            intrinsics=_intrinsics(params.get("intrinsics")),
        )


def _intrinsics(raw: Any) -> Mapping[str, Any] | None:
    """The ``intrinsics`` entry checked against the config schema's ``$defs/intrinsics``."""
    if raw is None:
        return None
    from lightning_pipe.params import validate

    return validate(raw, {"$ref": "#/$defs/intrinsics"}, "intrinsics")


# ----------------------------------------------------------------- pure association

def _slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Row-wise spherical interpolation of unit quaternions (x y z w), shortest path."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot).clip(-1.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    near = sin < 1e-9
    safe = np.where(near, 1.0, sin)
    a = np.where(near, 1.0 - w, np.sin((1.0 - w) * theta) / safe)
    b = np.where(near, w, np.sin(w * theta) / safe)
    out = a[:, None] * q0 + b[:, None] * q1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def associate_poses(image_ns: np.ndarray, pose_ns: np.ndarray, poses: np.ndarray,
                    tolerance_ns: int, mode: str = "nearest",
                    max_gap_ns: int = 250_000_000) -> tuple[np.ndarray, np.ndarray]:
    """Pose of each image stamp: (valid mask (N,), poses (N, 7)).

    ``nearest``: the closest pose, valid within ``tolerance_ns``. ``interpolate``: linear
    position and slerped rotation between the poses bracketing the stamp when they are at
    most ``max_gap_ns`` apart; otherwise the nearest pose within tolerance.
    ``pose_ns`` must be sorted and free of duplicates.
    """
    image_ns = np.asarray(image_ns, dtype=np.int64)
    n = len(image_ns)
    out = np.full((n, 7), np.nan)
    if len(pose_ns) == 0 or n == 0:
        return np.zeros(n, dtype=bool), out
    after = np.searchsorted(pose_ns, image_ns, side="left").clip(0, len(pose_ns) - 1)
    before = (after - 1).clip(0, None)
    d_after = np.abs(pose_ns[after] - image_ns)
    d_before = np.abs(pose_ns[before] - image_ns)
    nearest = np.where(d_before <= d_after, before, after)
    valid = np.minimum(d_before, d_after) <= tolerance_ns
    out[valid] = poses[nearest[valid]]
    if mode == "interpolate":
        lo = np.searchsorted(pose_ns, image_ns, side="right") - 1
        hi = lo + 1
        inside = (lo >= 0) & (hi < len(pose_ns))
        lo_c, hi_c = lo.clip(0, len(pose_ns) - 1), hi.clip(0, len(pose_ns) - 1)
        gap = pose_ns[hi_c] - pose_ns[lo_c]
        bracket = inside & (gap <= max_gap_ns) & (gap > 0)
        if bracket.any():
            i0, i1 = lo_c[bracket], hi_c[bracket]
            w = (image_ns[bracket] - pose_ns[i0]) / gap[bracket]
            p0, p1 = poses[i0], poses[i1]
            out[bracket, :3] = p0[:, :3] + w[:, None] * (p1[:, :3] - p0[:, :3])
            out[bracket, 3:] = _slerp(p0[:, 3:], p1[:, 3:], w)
        valid = valid | bracket
    return valid, out


def levels_at(query_ns: np.ndarray, level_ns: np.ndarray, level_values: np.ndarray
              ) -> np.ndarray:
    """Latest level at or before each query time (NaN before the first level message)."""
    if len(level_ns) == 0:
        return np.full(len(query_ns), np.nan, dtype=np.float64)
    order = np.argsort(level_ns, kind="stable")
    level_ns, level_values = np.asarray(level_ns)[order], np.asarray(level_values)[order]
    idx = np.searchsorted(level_ns, query_ns, side="right") - 1
    return np.where(idx >= 0, level_values[idx.clip(0, None)], np.nan)


# ---------------------------------------------------------------------- first pass

@dataclass
class _Camera:
    """What the first pass learns of one image topic."""

    name: str
    spec: Encoding | None = None
    size: tuple[int, int] | None = None  # (height, width)
    stamps: list[int] = field(default_factory=list)
    log_times: list[int] = field(default_factory=list)

    def add(self, source: Path, log_ns: int, msg: Any) -> None:
        stamp = ros2_msgs.stamp_to_ns(msg.header.stamp)
        spec = lookup(msg.encoding)
        if spec is None:
            raise InputError(source, f"{self.name} image at stamp {stamp} ns has unsupported "
                                     f"encoding '{msg.encoding}'; supported: {sorted(ENCODINGS)}")
        size = (int(msg.height), int(msg.width))
        if self.spec is None:
            if size[0] <= 0 or size[1] <= 0:
                raise InputError(source, f"{self.name} image has empty size {size}")
            self.spec, self.size = spec, size
        elif spec != self.spec:
            raise InputError(source, f"{self.name} image at stamp {stamp} ns has encoding "
                                     f"{spec.name}, earlier frames {self.spec.name}")
        elif self.size is not None and size != self.size:
            raise InputError(source, f"{self.name} image at stamp {stamp} ns is "
                                     f"{size[1]}x{size[0]}, earlier frames "
                                     f"{self.size[1]}x{self.size[0]} (mismatched sizes)")
        expected = int(msg.step) * int(msg.height)
        if len(msg.data) != expected:
            raise InputError(source, f"{self.name} image at stamp {stamp} ns holds "
                                     f"{len(msg.data)} bytes of data, expected step·height = "
                                     f"{int(msg.step)}·{int(msg.height)} = {expected}")
        if self.stamps and stamp <= self.stamps[-1]:
            raise InputError(source, f"{self.name} image stamps do not increase "
                                     f"({self.stamps[-1]} then {stamp} ns)")
        self.stamps.append(stamp)
        self.log_times.append(log_ns)


@dataclass(frozen=True)
class SequencePlan:
    """Everything decided before writing: which frames, their poses and levels, the camera."""

    encoding: Encoding
    height: int
    width: int
    stereo: bool
    calibration: PinholeCalibration
    sensor: SensorModel
    stamps_ns: np.ndarray        # (T,) kept frames
    poses: np.ndarray            # (T, 7)
    levels: np.ndarray           # (T,)
    capture_level: float
    levels_from: str
    frames_total: int
    frames_dropped_unposed: int
    frames_dropped_unpaired: int
    intrinsics_from: str = "camera_info"   # or "config" (the bag has no CameraInfo)


def _recorded_sensor(bag: BagReader) -> dict[str, Any]:
    record = bag.metadata.get(SENSOR_METADATA_NAME)
    if record is None:
        return {}
    out: dict[str, Any] = {}
    for name, text in record.items():
        if name == "cfa":
            out[name] = text
            continue
        try:
            number = float(text)
        except (TypeError, ValueError) as exc:
            raise InputError(bag.path, f"metadata {SENSOR_METADATA_NAME}: {name} = {text!r} "
                                       "is not a number") from exc
        if not math.isfinite(number):
            raise InputError(bag.path, f"metadata {SENSOR_METADATA_NAME}: {name} = {text!r} "
                                       "is not finite")
        out[name] = int(number) if name in ("bit_depth", "black_level", "white_level") else number
    return out


def plan_sequence(bag: BagReader, params: SequenceParams) -> SequencePlan:
    """First pass: read all but the pixels, check everything, decide every row."""
    topics, source = params.topics, bag.path
    bag.require_topic(topics.image, IMAGE_TYPE, "image")
    stereo = params.stereo and topics.image_right in bag.topics
    if params.stereo and not stereo:
        log.info("%s: no right image topic %s; ingesting the left camera only",
                 source, topics.image_right)
    given = params.intrinsics
    if stereo:
        bag.require_topic(topics.image_right, IMAGE_TYPE, "right image")
        if given is None or topics.camera_info_right in bag.topics \
                or given.get("baseline_m") is None:
            bag.require_topic(topics.camera_info_right, CAMERA_INFO_TYPE, "right camera_info")
    if given is None or topics.camera_info in bag.topics:
        try:
            bag.require_topic(topics.camera_info, CAMERA_INFO_TYPE, "camera_info")
        except InputError as exc:
            raise InputError(source, f"{exc.problem}; without CameraInfo, give the camera's "
                                     "intrinsics (fx, fy, cx, cy) in the sequence's config "
                                     "entry 'intrinsics'") from exc
    bag.require_topic(topics.pose, POSE_TYPE, "ground-truth pose")
    have_levels = topics.level in bag.topics
    if have_levels and bag.topics[topics.level].schema not in LEVEL_TYPES:
        raise InputError(source, f"level topic '{topics.level}' has type "
                                 f"{bag.topics[topics.level].schema}, expected {LEVEL_TYPES}")
    if not have_levels and params.capture_level is None:
        raise InputError(source, f"no level topic '{topics.level}' and no capture_level "
                                 f"parameter; topics in the bag: {bag.describe_topics()}")

    left, right = _Camera("left"), _Camera("right")
    infos: dict[str, Any] = {}
    pose_ns: list[int] = []
    pose_rows: list[list[float]] = []
    level_ns: list[int] = []
    level_values: list[float] = []
    wanted = [topics.image, topics.camera_info, topics.pose]
    if stereo:
        wanted += [topics.image_right, topics.camera_info_right]
    if have_levels:
        wanted.append(topics.level)
    for topic, log_ns, msg in bag.messages(wanted):
        if topic == topics.image:
            left.add(source, log_ns, msg)
        elif stereo and topic == topics.image_right:
            right.add(source, log_ns, msg)
        elif topic in (topics.camera_info, topics.camera_info_right):
            infos.setdefault(topic, msg)
        elif topic == topics.pose:
            p, q = msg.pose.position, msg.pose.orientation
            pose_ns.append(ros2_msgs.stamp_to_ns(msg.header.stamp))
            pose_rows.append([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
        elif topic == topics.level:
            value = float(msg.data)
            if not 0.0 <= value <= 1.0:  # also refuses NaN
                raise InputError(source, f"level message at {log_ns} ns holds {value}, "
                                         "outside [0, 1]")
            level_ns.append(log_ns)
            level_values.append(value)

    if not left.stamps:
        raise InputError(source, f"image topic '{topics.image}' holds no messages")
    assert left.spec is not None and left.size is not None
    if stereo:
        if not right.stamps:
            raise InputError(source, f"right image topic '{topics.image_right}' holds no messages")
        assert right.spec is not None and right.size is not None  # set with the first message
        if right.spec != left.spec or right.size != left.size:
            raise InputError(source, f"left and right images differ: left {left.spec.name} "
                                     f"{left.size[1]}x{left.size[0]}, right {right.spec.name} "
                                     f"{right.size[1]}x{right.size[0]} (mismatched sizes)")
    height, width = left.size

    calibration = _calibration(source, infos.get(topics.camera_info),
                               infos.get(topics.camera_info_right) if stereo else None,
                               height, width, topics, given, stereo)

    stamps = np.asarray(left.stamps, dtype=np.int64)
    frames_total = len(stamps)
    paired = np.isin(stamps, np.asarray(right.stamps, dtype=np.int64)) if stereo \
        else np.ones(frames_total, dtype=bool)
    if stereo and not paired.any():
        raise InputError(source, "no left image has a right image with the same stamp")

    if not pose_ns:
        raise InputError(source, f"pose topic '{topics.pose}' holds no messages")
    pose_arr = np.asarray(pose_rows, dtype=np.float64)
    if not np.all(np.isfinite(pose_arr)):
        raise InputError(source, "ground-truth poses hold NaN or infinite values")
    norms = np.linalg.norm(pose_arr[:, 3:], axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-2):
        raise InputError(source, "ground-truth pose quaternions are not unit length")
    pose_arr[:, 3:] /= norms[:, None]
    pose_t = np.asarray(pose_ns, dtype=np.int64)
    order = np.argsort(pose_t, kind="stable")
    pose_t, pose_arr = pose_t[order], pose_arr[order]
    unique = np.concatenate([[True], np.diff(pose_t) > 0])
    pose_t, pose_arr = pose_t[unique], pose_arr[unique]

    posed, poses = associate_poses(stamps, pose_t, pose_arr, params.tolerance_ns,
                                   params.pose_association, params.max_gap_ns)
    keep = posed & paired
    dropped_unposed = int((~posed).sum())
    dropped_unpaired = int((posed & ~paired).sum())
    if dropped_unposed:
        log.warning("%s: dropped %d of %d frames without a pose within %.1f ms",
                    source, dropped_unposed, frames_total, params.tolerance_ns / 1e6)
    if dropped_unpaired:
        log.warning("%s: dropped %d frames without a right image of the same stamp",
                    source, dropped_unpaired)
    if not keep.any():
        raise InputError(source, f"no frame has a pose within {params.tolerance_ns / 1e6:g} ms "
                                 f"({len(pose_t)} poses over {pose_t[0] / 1e9:.3f}–"
                                 f"{pose_t[-1] / 1e9:.3f} s, images over {stamps[0] / 1e9:.3f}–"
                                 f"{stamps[-1] / 1e9:.3f} s)")

    log_times = np.asarray(left.log_times, dtype=np.int64)[keep]
    levels = levels_at(log_times, np.asarray(level_ns, dtype=np.int64),
                       np.asarray(level_values, dtype=np.float64))
    levels_from = "topic" if have_levels else "params"
    if np.isnan(levels).any():
        if params.capture_level is None:
            first = int(np.flatnonzero(np.isnan(levels))[0])
            raise InputError(source, f"frame at {stamps[keep][first]} ns comes before any level "
                                     f"message on '{topics.level}' and no capture_level "
                                     "parameter is given")
        levels = np.where(np.isnan(levels), params.capture_level, levels)
    if params.capture_level is not None:
        capture_level = params.capture_level
    else:
        capture_level = Counter(np.round(levels, 6).tolist()).most_common(1)[0][0]

    encoding = left.spec
    sensor = build_sensor(source, params.sensor, _recorded_sensor(bag), encoding.cfa, log)
    max_sample = np.iinfo(encoding.dtype).max
    if sensor.white_level > max_sample:
        raise InputError(source, f"white level {sensor.white_level} exceeds the {encoding.bits}-bit "
                                 f"samples of {encoding.name}")
    return SequencePlan(
        encoding=encoding, height=height, width=width, stereo=stereo,
        calibration=calibration, sensor=sensor, stamps_ns=stamps[keep], poses=poses[keep],
        levels=levels.astype(np.float32), capture_level=float(capture_level),
        levels_from=levels_from, frames_total=frames_total,
        frames_dropped_unposed=dropped_unposed, frames_dropped_unpaired=dropped_unpaired,
        intrinsics_from="camera_info" if infos.get(topics.camera_info) is not None else "config",
    )


def _given_calibration(source: Path, given: Mapping[str, Any], right_info: Any, height: int,
                       width: int, stereo: bool) -> PinholeCalibration:
    """The config's intrinsics (the bag has no CameraInfo); the baseline from the bag's right
    CameraInfo when there is one, else from ``intrinsics.baseline_m``."""
    baseline = 0.0
    if stereo:
        if right_info is not None and float(right_info.p[0]) > 0:
            baseline = -float(right_info.p[3]) / float(right_info.p[0])
            if not baseline > 0:  # the same check as with the bag's own intrinsics
                raise InputError(source, f"right CameraInfo P[3] = {right_info.p[3]} gives "
                                         f"baseline {baseline} m; expected P[3] = "
                                         "-fx·baseline < 0")
        elif given.get("baseline_m") is not None:
            baseline = float(given["baseline_m"])
        else:
            raise InputError(source, "stereo without right CameraInfo needs intrinsics.baseline_m")
    if given.get("distortion") and any(float(d) != 0.0 for d in given["distortion"]):
        log.warning("%s: intrinsics.distortion is recorded in the frame table but not applied: "
                    "the pipeline expects rectified (undistorted) images", source)
    log.info("%s: no CameraInfo; using the intrinsics from config (fx %g, fy %g, cx %g, cy %g)",
             source, given["fx"], given["fy"], given["cx"], given["cy"])
    return PinholeCalibration(width, height, float(given["fx"]), float(given["fy"]),
                              float(given["cx"]), float(given["cy"]), baseline)


def _warn_if_disagree(source: Path, given: Mapping[str, Any] | None,
                      calibration: PinholeCalibration) -> None:
    if given is None:
        return
    differ = [f"{k} {given[k]:g} (config) vs {getattr(calibration, k):g} (CameraInfo)"
              for k in ("fx", "fy", "cx", "cy")
              if abs(float(given[k]) - getattr(calibration, k))
              > INTRINSICS_RTOL * max(abs(getattr(calibration, k)), 1.0)]
    if differ:
        log.warning("%s: the config's intrinsics disagree with the bag's CameraInfo (%s); "
                    "using the CameraInfo", source, "; ".join(differ))


def _calibration(source: Path, info: Any, right_info: Any, height: int, width: int,
                 topics: Topics, given: Mapping[str, Any] | None = None,
                 stereo: bool = False) -> PinholeCalibration:
    if info is None and given is not None:
        return _given_calibration(source, given, right_info, height, width, stereo)
    if info is None:
        raise InputError(source, f"camera_info topic '{topics.camera_info}' holds no messages")
    for name, msg in (("camera_info", info), ("right camera_info", right_info)):
        if msg is None:
            continue
        if (int(msg.width), int(msg.height)) not in ((width, height), (0, 0)):
            raise InputError(source, f"{name} says {msg.width}x{msg.height} but the images are "
                                     f"{width}x{height} (mismatched sizes)")
    try:
        calibration = calibration_from_camera_info(info, right_info)
    except ValueError as exc:
        raise InputError(source, f"unusable CameraInfo ({exc})") from exc
    if right_info is not None and calibration.baseline_m <= 0:
        raise InputError(source, f"right CameraInfo P[3] = {right_info.p[3]} gives baseline "
                                 f"{calibration.baseline_m} m; expected P[3] = -fx·baseline < 0")
    _warn_if_disagree(source, given, calibration)
    return PinholeCalibration(width, height, calibration.fx, calibration.fy, calibration.cx,
                              calibration.cy, calibration.baseline_m)


# --------------------------------------------------------------------- second pass

def assemble_frames(events: Iterable[tuple[str, int, Any]], stamps_ns: np.ndarray,
                    left_topic: str, right_topic: str | None,
                    decode: Callable[[Any], np.ndarray], source: str | Path,
                    max_pending: int = 64) -> Iterator[tuple[int, np.ndarray, np.ndarray | None]]:
    """Yield (frame_index, left, right) in frame order as the image messages stream past.

    Only frames of ``stamps_ns`` are decoded; a left image waits for its right mate in a
    buffer of at most ``max_pending`` frames, so memory stays bounded.
    """
    index_of = {int(s): i for i, s in enumerate(stamps_ns)}
    pending: dict[int, list[np.ndarray | None]] = {}
    next_index = 0
    for topic, _log_ns, msg in events:
        index = index_of.get(ros2_msgs.stamp_to_ns(msg.header.stamp))
        if index is None or index < next_index:
            continue
        slot = pending.setdefault(index, [None, None])
        slot[0 if topic == left_topic else 1] = decode(msg)
        while next_index in pending and pending[next_index][0] is not None and (
                right_topic is None or pending[next_index][1] is not None):
            left, right = pending.pop(next_index)
            assert left is not None
            yield next_index, left, right
            next_index += 1
        if len(pending) > max_pending:
            raise InputError(source, f"more than {max_pending} frames wait for their left or "
                                     "right image; the bag's cameras are too far out of step")
    if next_index != len(stamps_ns):
        raise InputError(source, f"only {next_index} of {len(stamps_ns)} planned frames were "
                                 "found on the second pass (file changed while reading?)")


def ingest_sequence(bag_path: str | Path, out_path: str | Path, gt_tum: str | Path | None,
                    params: SequenceParams) -> SequencePlan:
    """Write the frame table (and optionally the TUM ground truth) of one bag."""
    from tqdm import tqdm

    refuse_overwriting_inputs([bag_path], [p for p in (out_path, gt_tum) if p is not None])
    bag = BagReader(bag_path)
    plan = plan_sequence(bag, params)
    source = file_fingerprint(bag.path)
    metadata = {
        "intrinsics": plan.calibration.intrinsics,
        "intrinsics_from": plan.intrinsics_from,
        "baseline_m": plan.calibration.baseline_m,
        "sensor": plan.sensor.to_json(),
        "encoding": plan.encoding.name,
        "capture_level": plan.capture_level,
        "levels_from": plan.levels_from,
        "topics": params.topics.to_json(),
        "source": source,
        "association_tolerance_ns": params.tolerance_ns,
        "pose_association": params.pose_association,
        "frames_total": plan.frames_total,
        "frames_dropped_unposed": plan.frames_dropped_unposed,
        "frames_dropped_unpaired": plan.frames_dropped_unpaired,
    }
    if plan.intrinsics_from == "config" and params.intrinsics is not None:
        metadata["distortion"] = {"model": params.intrinsics["distortion_model"],
                                  "coefficients": list(params.intrinsics["distortion"])}
    sensor, spec = plan.sensor, plan.encoding

    def decode(msg: Any) -> np.ndarray:
        try:
            pixels = image_pixels(msg, spec)
        except ValueError as exc:
            stamp = ros2_msgs.stamp_to_ns(msg.header.stamp)
            raise InputError(bag.path, f"image at stamp {stamp} ns: {exc}") from exc
        return decode_linear(pixels, spec, sensor.black_level, sensor.white_level)

    topics = params.topics
    image_topics = [topics.image] + ([topics.image_right] if plan.stereo else [])
    frames = assemble_frames(bag.messages(image_topics), plan.stamps_ns, topics.image,
                             topics.image_right if plan.stereo else None, decode, bag.path)
    # All outputs or none: the TUM file is written (beside its target) before the frame
    # table, and published after it; if publishing it fails, the table is taken back.
    with contextlib.ExitStack() as stack:
        if gt_tum is not None:
            tum_tmp = stack.enter_context(atomic_path(gt_tum))
            write_tum(tum_tmp, plan.stamps_ns / 1e9, plan.poses)
        published = False
        try:
            with frame_writer(out_path, plan.height, plan.width, metadata, stereo=plan.stereo,
                              rows_per_group=params.chunk_frames) as writer:
                for index, left, right in tqdm(frames, total=len(plan.stamps_ns),
                                               desc="ingest", unit="frame", leave=False):
                    row = {"frame_index": index, "timestamp_ns": int(plan.stamps_ns[index]),
                           "level": float(plan.levels[index]), "image": left,
                           **{c: float(v) for c, v in zip(POSE_COLUMNS, plan.poses[index],
                                                          strict=True)}}
                    if plan.stereo:
                        row["image_right"] = right
                    writer.append(**row)
            published = True
            stack.close()  # publish the TUM file now, while a failure can still roll back
        except BaseException:
            if published:
                Path(out_path).unlink(missing_ok=True)
            raise
    log.info("%s: %d frames (%s, %dx%d, %s) -> %s", bag.path, len(plan.stamps_ns),
             "stereo" if plan.stereo else "mono", plan.width, plan.height, spec.name, out_path)
    return plan
