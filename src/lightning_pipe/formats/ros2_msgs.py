"""ROS 2 message definitions (``ros2msg`` text) for the topics the pipeline records.

The text is what ``rosidl`` ships for each type (comments dropped), with dependencies
appended after ``MSG:`` separators exactly as ROS 2 bag recorders embed them in MCAP
schemas, so any ROS 2 tool (Foxglove, ros2 bag, rosbags) decodes the files.
"""

from __future__ import annotations

from typing import Any

_SEPARATOR = "=" * 80

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_ROI = "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
_POINT = "float64 x\nfloat64 y\nfloat64 z\n"
_QUATERNION = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_POSE = "Point position\nQuaternion orientation\n"

_IMAGE = (
    "std_msgs/Header header\n"
    "uint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\n"
    "uint8[] data\n"
)
_CAMERA_INFO = (
    "std_msgs/Header header\n"
    "uint32 height\nuint32 width\nstring distortion_model\n"
    "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\n"
    "uint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n"
)
_POSE_STAMPED = "std_msgs/Header header\nPose pose\n"
_FLOAT32 = "float32 data\n"


def _with_dependencies(main: str, *deps: tuple[str, str]) -> str:
    parts = [main]
    for name, text in deps:
        parts.append(f"{_SEPARATOR}\nMSG: {name}\n{text}")
    return "\n".join(parts)


_HEADER_DEPS = (("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME))

IMAGE = ("sensor_msgs/msg/Image", _with_dependencies(_IMAGE, *_HEADER_DEPS))
CAMERA_INFO = ("sensor_msgs/msg/CameraInfo", _with_dependencies(
    _CAMERA_INFO, *_HEADER_DEPS, ("sensor_msgs/RegionOfInterest", _ROI)))
POSE_STAMPED = ("geometry_msgs/msg/PoseStamped", _with_dependencies(
    _POSE_STAMPED, *_HEADER_DEPS, ("geometry_msgs/Pose", _POSE),
    ("geometry_msgs/Point", _POINT), ("geometry_msgs/Quaternion", _QUATERNION)))
FLOAT32 = ("std_msgs/msg/Float32", _FLOAT32)


def header(stamp_ns: int, frame_id: str) -> dict[str, Any]:
    """A std_msgs/Header for an integer nanosecond stamp."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def stamp_to_ns(stamp: Any) -> int:
    """Nanoseconds of a decoded builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
