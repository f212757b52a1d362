"""ROS 2 MCAP bags of a camera run: the format a real robot records and the simulator writes.

A bag holds Bayer (or mono/colour) images per camera, their CameraInfo, the ground-truth
camera pose and the commanded light level, encoded as CDR with the real ROS 2 message
definitions, plus an MCAP metadata record ``lightning_pipe.sensor`` with the sensor model
(black/white level, ...) that a ROS Image cannot carry. Layout: ``docs/formats.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.formats import ros2_msgs
from lightning_pipe.formats.encodings import Encoding, lookup
from lightning_pipe.params import defaults
from lightning_pipe.sensor import SensorModel

SENSOR_METADATA_NAME = "lightning_pipe.sensor"
WORLD_FRAME = "world"
_TOPICS: dict[str, str] = defaults("recording.topics")


@dataclass(frozen=True)
class Topics:
    """Topic names of one recording; every one is configurable (``topics:`` in config)."""

    image: str = _TOPICS["image"]  # the defaults are the config schema's ($defs/topics)
    image_right: str = _TOPICS["image_right"]
    camera_info: str = _TOPICS["camera_info"]
    camera_info_right: str = _TOPICS["camera_info_right"]
    pose: str = _TOPICS["pose"]
    level: str = _TOPICS["level"]

    def to_json(self) -> dict[str, str]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: Any, key: str = "topics") -> Topics:
        """Topics from a (partial) mapping; missing names keep their defaults.

        Raises ConfigError naming ``key.<name>`` for unknown names or non-topic values.
        """
        if d is None:
            return cls()
        if not isinstance(d, dict):
            raise ConfigError(key, f"must be a mapping of topic names, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        for name, value in d.items():
            if name not in known:
                raise ConfigError(f"{key}.{name}", f"unknown topic role; known: {sorted(known)}")
            if not isinstance(value, str) or not value.startswith("/") or value.strip() != value:
                raise ConfigError(f"{key}.{name}", f"must be a topic name starting with '/', "
                                                   f"got {value!r}")
        return cls(**d)


@dataclass(frozen=True)
class PinholeCalibration:
    """Intrinsics of the (rectified) camera pair; ``baseline_m`` = 0 for a single camera."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    baseline_m: float = 0.0

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        values = (self.fx, self.fy, self.cx, self.cy, self.baseline_m)
        if not all(math.isfinite(v) for v in values) or self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"need finite intrinsics with fx, fy > 0, got {values}")
        if self.baseline_m < 0:
            raise ValueError(f"baseline must be >= 0, got {self.baseline_m}")

    @property
    def intrinsics(self) -> dict[str, float]:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}

    def k_matrix(self) -> list[float]:
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    def p_matrix(self, right: bool = False) -> list[float]:
        """Projection matrix; the right camera's ``P[3] = -fx·baseline`` (ROS convention)."""
        tx = -self.fx * self.baseline_m if right else 0.0
        return [self.fx, 0.0, self.cx, tx, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]

    def camera_info(self, stamp_ns: int, frame_id: str, right: bool = False) -> dict[str, Any]:
        """A sensor_msgs/CameraInfo message (plumb_bob, zero distortion, identity R)."""
        return {
            "header": ros2_msgs.header(stamp_ns, frame_id),
            "height": self.height,
            "width": self.width,
            "distortion_model": "plumb_bob",
            "d": [0.0] * 5,
            "k": self.k_matrix(),
            "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "p": self.p_matrix(right),
            "binning_x": 0,
            "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
        }


def sensor_metadata(sensor: SensorModel) -> dict[str, str]:
    """The ``lightning_pipe.sensor`` MCAP metadata record (MCAP metadata values are strings)."""
    return {k: str(v) for k, v in sensor.to_json().items()}


class SequenceBagWriter:
    """Write one camera run as a ROS 2 MCAP bag that appears atomically on clean close.

    Use as a context manager. Per frame, ``write_frame`` records the commanded level,
    each camera's CameraInfo and Image with the same stamp; ``write_pose`` records
    ground truth at its own rate. An exception inside the block leaves no file.
    """

    def __init__(
        self,
        path: str | Path,
        calibration: PinholeCalibration,
        sensor: SensorModel,
        topics: Topics = Topics(),  # noqa: B008 - frozen dataclass, safe default
        stereo: bool = True,
        encoding: str = "bayer_rggb16",
        frame_ids: tuple[str, str] = ("cam0", "cam1"),
        chunk_size: int = 4 * 1024 * 1024,
        record_sensor: bool = True,
    ):
        spec = lookup(encoding)
        if spec is None:
            raise ValueError(f"unsupported image encoding {encoding!r}")
        if spec.cfa is not None and spec.cfa != sensor.cfa:
            raise ValueError(f"encoding {encoding} does not match the sensor's CFA {sensor.cfa}")
        if spec.bits < sensor.bit_depth:
            raise ValueError(f"encoding {encoding} cannot hold a {sensor.bit_depth}-bit sensor")
        self.path = Path(path)
        self.calibration = calibration
        self.sensor = sensor
        self.topics = topics
        self.stereo = stereo
        self.encoding: Encoding = spec
        self.frame_ids = frame_ids
        self.chunk_size = chunk_size
        self.record_sensor = record_sensor  # False mimics a real robot's bag (no record)
        self.frames_written = 0
        self.poses_written = 0
        self._ctx: Any = None
        self._file: IO[bytes] | None = None
        self._writer: Any = None
        self._schemas: dict[str, Any] = {}
        self._sequence: dict[str, int] = {}

    def __enter__(self) -> SequenceBagWriter:
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer

        self._ctx = atomic_path(self.path)
        tmp = self._ctx.__enter__()
        try:
            self._file = open(tmp, "wb")  # noqa: SIM115 - closed in __exit__
            self._writer = Writer(self._file, chunk_size=self.chunk_size,
                                  compression=CompressionType.ZSTD)
            for role, (name, text) in {"image": ros2_msgs.IMAGE,
                                       "camera_info": ros2_msgs.CAMERA_INFO,
                                       "pose": ros2_msgs.POSE_STAMPED,
                                       "level": ros2_msgs.FLOAT32}.items():
                self._schemas[role] = self._writer.register_msgdef(name, text)
            if self.record_sensor:
                self._writer.add_metadata(SENSOR_METADATA_NAME, sensor_metadata(self.sensor))
        except BaseException as exc:
            self._close(exc)
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._close(exc)

    def _close(self, exc: BaseException | None) -> None:
        ctx, self._ctx = self._ctx, None
        try:
            if exc is None and self._writer is not None:
                self._writer.finish()
        except BaseException as finish_exc:
            exc = finish_exc
            raise
        finally:
            if self._file is not None:
                self._file.close()
            self._file = self._writer = None
            if ctx is not None:
                if exc is None:
                    ctx.__exit__(None, None, None)
                else:
                    ctx.__exit__(type(exc), exc, exc.__traceback__)

    def write_raw(self, topic: str, role: str, message: dict[str, Any], stamp_ns: int) -> None:
        """Write any message of a registered type (``image``, ``camera_info``, ``pose``,
        ``level``) unchecked: for extra topics and for making deliberately odd bags in tests."""
        if self._writer is None:
            raise RuntimeError(f"{self.path}: writer is not open (use it as a context manager)")
        seq = self._sequence.get(topic, 0)
        self._writer.write_message(topic, self._schemas[role], message, log_time=stamp_ns,
                                   publish_time=stamp_ns, sequence=seq)
        self._sequence[topic] = seq + 1

    def _image_message(self, stamp_ns: int, frame_id: str, pixels: np.ndarray) -> dict[str, Any]:
        spec = self.encoding
        expected = spec.shape(self.calibration.height, self.calibration.width)
        arr = np.asarray(pixels)
        if arr.shape != expected:
            raise ValueError(f"{self.path}: image of shape {arr.shape}, calibration says {expected}")
        if arr.dtype != spec.dtype:
            if not np.issubdtype(arr.dtype, np.integer):
                raise ValueError(f"{self.path}: {spec.name} needs integer samples, got {arr.dtype}")
            if arr.size and (arr.min() < 0 or arr.max() > np.iinfo(spec.dtype).max):
                raise ValueError(f"{self.path}: samples out of range for {spec.name}")
        if spec.bits == 16 and arr.size and int(arr.max()) > 2**self.sensor.bit_depth - 1:
            raise ValueError(f"{self.path}: samples above the {self.sensor.bit_depth}-bit range")
        data = np.ascontiguousarray(arr, dtype=spec.dtype.newbyteorder("<")).tobytes()
        return {
            "header": ros2_msgs.header(stamp_ns, frame_id),
            "height": self.calibration.height,
            "width": self.calibration.width,
            "encoding": spec.name,
            "is_bigendian": 0,
            "step": self.calibration.width * spec.bytes_per_pixel,
            "data": data,
        }

    def write_frame(self, stamp_ns: int, mosaic_left: np.ndarray,
                    mosaic_right: np.ndarray | None = None, level: float | None = None) -> None:
        """Record one synchronised frame (both cameras share ``stamp_ns``) and its light level."""
        stamp_ns = int(stamp_ns)
        if stamp_ns < 0:
            raise ValueError(f"{self.path}: negative stamp {stamp_ns}")
        if self.stereo and mosaic_right is None:
            raise ValueError(f"{self.path}: stereo bag needs a right image for every frame")
        if not self.stereo and mosaic_right is not None:
            raise ValueError(f"{self.path}: right image given to a monocular bag")
        left = self._image_message(stamp_ns, self.frame_ids[0], mosaic_left)
        right = (self._image_message(stamp_ns, self.frame_ids[1], mosaic_right)
                 if mosaic_right is not None else None)
        if level is not None:
            if not (math.isfinite(level) and 0.0 <= level <= 1.0):
                raise ValueError(f"{self.path}: light level {level} outside [0, 1]")
            self.write_raw(self.topics.level, "level", {"data": float(level)}, stamp_ns)
        self.write_raw(self.topics.camera_info, "camera_info",
                    self.calibration.camera_info(stamp_ns, self.frame_ids[0]), stamp_ns)
        self.write_raw(self.topics.image, "image", left, stamp_ns)
        if right is not None:
            self.write_raw(self.topics.camera_info_right, "camera_info",
                        self.calibration.camera_info(stamp_ns, self.frame_ids[1], right=True),
                        stamp_ns)
            self.write_raw(self.topics.image_right, "image", right, stamp_ns)
        self.frames_written += 1

    def write_level(self, stamp_ns: int, level: float) -> None:
        """Record a change of the commanded light level between frames."""
        if not (math.isfinite(level) and 0.0 <= level <= 1.0):
            raise ValueError(f"{self.path}: light level {level} outside [0, 1]")
        self.write_raw(self.topics.level, "level", {"data": float(level)}, int(stamp_ns))

    def write_pose(self, stamp_ns: int, pose7: np.ndarray) -> None:
        """Record the ground-truth camera-to-world pose of cam0 (tx ty tz qx qy qz qw)."""
        pose = np.asarray(pose7, dtype=np.float64)
        if pose.shape != (7,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"{self.path}: pose must be 7 finite numbers, got {pose}")
        norm = float(np.linalg.norm(pose[3:]))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f"{self.path}: quaternion norm {norm:.6f} is not 1")
        q = pose[3:] / norm
        message = {
            "header": ros2_msgs.header(stamp_ns, WORLD_FRAME),
            "pose": {"position": {"x": pose[0], "y": pose[1], "z": pose[2]},
                     "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}},
        }
        self.write_raw(self.topics.pose, "pose", message, int(stamp_ns))
        self.poses_written += 1


# --------------------------------------------------------------------------- reading

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class TopicInfo:
    schema: str
    message_count: int


class BagReader:
    """Read access to a ROS 2 MCAP bag that turns every library failure into InputError.

    Opening checks the magic at both ends and reads the summary (so a truncated bag is
    refused before anything is decoded); ``messages`` streams decoded messages one at a time.
    """

    def __init__(self, path: str | Path):
        from mcap.reader import make_reader

        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(self.path, "bag file does not exist")
        size = self.path.stat().st_size
        with open(self.path, "rb") as fh:
            head = fh.read(len(MCAP_MAGIC))
            fh.seek(max(0, size - len(MCAP_MAGIC)))
            tail = fh.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise InputError(self.path, "not an MCAP file (bad magic bytes at the start)")
            if size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC:
                raise InputError(self.path, "truncated MCAP file (no closing magic; the "
                                            "recording was cut off — try `mcap recover`)")
            try:
                fh.seek(0)
                reader = make_reader(fh)
                summary = reader.get_summary()
                metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            except Exception as exc:  # mcap raises assorted errors on corrupt bytes
                raise InputError(self.path, f"corrupt MCAP file ({type(exc).__name__}: {exc})"
                                 ) from exc
        if summary is None:
            raise InputError(self.path, "MCAP file has no summary section (truncated?)")
        # Without chunk indexes (rosbag2's noChunking) the mcap reader can order messages by
        # log time only by sorting the whole bag in memory; such a bag is read in file order
        # instead, and its log times are checked to increase (``messages``).
        self.indexed = bool(summary.chunk_indexes)
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        self.topics: dict[str, TopicInfo] = {}
        for channel_id, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            self.topics[channel.topic] = TopicInfo(schema.name if schema else "?",
                                                   int(counts.get(channel_id, 0)))
        self.metadata: dict[str, dict[str, str]] = metadata

    def describe_topics(self) -> str:
        """``topic (type, N msgs)`` list for error messages."""
        if not self.topics:
            return "none"
        return ", ".join(f"{t} ({i.schema}, {i.message_count} msgs)"
                         for t, i in sorted(self.topics.items()))

    def require_topic(self, topic: str, schema: str, role: str) -> None:
        """InputError unless ``topic`` exists with type ``schema``; lists the topics that do."""
        info = self.topics.get(topic)
        if info is None:
            raise InputError(self.path, f"no {role} topic '{topic}'; topics in the bag: "
                                        f"{self.describe_topics()}")
        if info.schema != schema:
            raise InputError(self.path, f"topic '{topic}' has type {info.schema}, expected {schema}")

    def messages(self, topics: list[str]) -> Iterator[tuple[str, int, Any]]:
        """Yield (topic, log_time_ns, decoded message) in log-time order, one at a time."""
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with open(self.path, "rb") as fh:
            reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
            stream = reader.iter_decoded_messages(topics=topics, log_time_order=self.indexed)
            last = -1
            while True:
                try:
                    _schema, channel, message, decoded = next(stream)
                except StopIteration:
                    return
                except Exception as exc:  # decompression, CRC, CDR and record errors
                    raise InputError(self.path, f"corrupt MCAP data ({type(exc).__name__}: "
                                                f"{exc})") from exc
                log_time = int(message.log_time)
                if log_time < last:  # only possible in file order (an unchunked bag)
                    raise InputError(self.path, f"unchunked MCAP whose messages are not in "
                                                f"log-time order (at {log_time} ns); re-chunk "
                                                "it with `mcap convert`")
                last = log_time
                yield channel.topic, log_time, decoded


def calibration_from_camera_info(info: Any, right_info: Any | None) -> PinholeCalibration:
    """Pinhole intrinsics from CameraInfo K; baseline from the right camera's P[3] = -fx·b."""
    k = [float(v) for v in info.k]
    baseline = 0.0
    if right_info is not None:
        p = [float(v) for v in right_info.p]
        if p[0] <= 0:
            raise ValueError(f"right CameraInfo has P[0] = {p[0]}")
        baseline = -p[3] / p[0]
    return PinholeCalibration(int(info.width), int(info.height), k[0], k[4], k[2], k[5],
                              baseline)


def image_pixels(message: Any, spec: Encoding) -> np.ndarray:
    """The samples of a decoded sensor_msgs/Image as an array of ``spec``'s shape.

    Honours ``step`` (row padding) and ``is_bigendian``; raises ValueError on a payload
    that does not fit the declared size.
    """
    height, width, step = int(message.height), int(message.width), int(message.step)
    row_bytes = width * spec.bytes_per_pixel
    data = message.data
    buf = data if isinstance(data, bytes | bytearray | memoryview) else bytes(data)
    if step < row_bytes:
        raise ValueError(f"step {step} is smaller than width·{spec.bytes_per_pixel} = {row_bytes}")
    if len(buf) != step * height:  # shorter: truncated; longer: a wrong size or step
        raise ValueError(f"image data holds {len(buf)} bytes, expected step·height = "
                         f"{step}·{height} = {step * height}")
    rows = np.frombuffer(buf, dtype=np.uint8, count=step * height).reshape(height, step)
    dtype = spec.dtype.newbyteorder(">" if message.is_bigendian else "<")
    samples = np.ascontiguousarray(rows[:, :row_bytes]).view(dtype)
    return samples.reshape(spec.shape(height, width)).astype(spec.dtype)
