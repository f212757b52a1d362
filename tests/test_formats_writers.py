"""Writers of the raw formats: files that the standard readers (mcap_ros2, rawpy, OpenEXR) open."""

from __future__ import annotations

import numpy as np
import pytest

from lightning_pipe.errors import ConfigError
from lightning_pipe.formats.dng import write_dng
from lightning_pipe.formats.exr import write_exr
from lightning_pipe.formats.rosbag import (
    SENSOR_METADATA_NAME,
    PinholeCalibration,
    SequenceBagWriter,
    Topics,
)
from lightning_pipe.sensor import CFA_PATTERNS, SensorModel

H, W = 24, 32
CAL = PinholeCalibration(W, H, fx=30.0, fy=31.0, cx=15.5, cy=11.5, baseline_m=0.12)


def _mosaic(seed: int, sensor: SensorModel = SensorModel()) -> np.ndarray:  # noqa: B008
    rng = np.random.default_rng(seed)
    return rng.integers(sensor.black_level, sensor.white_level + 1, (H, W)).astype(np.uint16)


def _write_bag(path, frames: int = 3, stereo: bool = True):
    left = [_mosaic(i) for i in range(frames)]
    with SequenceBagWriter(path, CAL, SensorModel(), stereo=stereo) as bag:
        for i, m in enumerate(left):
            bag.write_frame(1_000_000_000 + i * 50_000_000, m, m[::-1].copy() if stereo else None,
                            level=0.5)
            bag.write_pose(1_000_000_000 + i * 50_000_000, [i, 0, 0, 0, 0, 0, 1])
    return left


def test_bag_decodes_as_ros2_messages(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages

    path = tmp_path / "run.mcap"
    left = _write_bag(path)
    by_topic: dict[str, list] = {}
    for msg in read_ros2_messages(str(path)):
        by_topic.setdefault(msg.channel.topic, []).append(msg)
    topics = Topics()
    assert {t: len(v) for t, v in by_topic.items()} == {
        topics.image: 3, topics.image_right: 3, topics.camera_info: 3,
        topics.camera_info_right: 3, topics.pose: 3, topics.level: 3}
    image = by_topic[topics.image][1]
    assert image.schema.name == "sensor_msgs/msg/Image"
    img = image.ros_msg
    assert (img.encoding, img.height, img.width, img.step, img.is_bigendian) == \
        ("bayer_rggb16", H, W, 2 * W, 0)
    assert img.header.stamp.sec == 1 and img.header.stamp.nanosec == 50_000_000
    np.testing.assert_array_equal(np.frombuffer(bytes(img.data), "<u2").reshape(H, W), left[1])
    info = by_topic[topics.camera_info][0].ros_msg
    assert by_topic[topics.camera_info][0].schema.name == "sensor_msgs/msg/CameraInfo"
    assert list(info.k) == [30.0, 0.0, 15.5, 0.0, 31.0, 11.5, 0.0, 0.0, 1.0]
    assert info.distortion_model == "plumb_bob" and list(info.d) == [0.0] * 5
    assert info.p[3] == 0.0
    right_info = by_topic[topics.camera_info_right][0].ros_msg
    assert right_info.p[3] == pytest.approx(-30.0 * 0.12)
    assert right_info.roi.do_rectify is False
    pose = by_topic[topics.pose][2]
    assert pose.schema.name == "geometry_msgs/msg/PoseStamped"
    assert pose.ros_msg.pose.position.x == 2.0 and pose.ros_msg.pose.orientation.w == 1.0
    assert pose.ros_msg.header.frame_id == "world"
    level = by_topic[topics.level][0]
    assert level.schema.name == "std_msgs/msg/Float32" and level.ros_msg.data == 0.5
    with open(path, "rb") as fh:
        records = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert records[SENSOR_METADATA_NAME] == {k: str(v) for k, v in SensorModel().to_json().items()}


def test_bag_appears_only_on_clean_close(tmp_path):
    path = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError), SequenceBagWriter(path, CAL, SensorModel()) as bag:
        bag.write_frame(0, _mosaic(0), _mosaic(1), 0.5)
        assert not path.exists()
        raise RuntimeError("simulator crashed")
    assert not path.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("bad", [
    lambda bag: bag.write_frame(0, np.zeros((H, W + 2), np.uint16), np.zeros((H, W), np.uint16)),
    lambda bag: bag.write_frame(0, np.zeros((H, W), np.uint16), None),
    lambda bag: bag.write_frame(0, np.full((H, W), 5000, np.uint16), np.zeros((H, W), np.uint16)),
    lambda bag: bag.write_frame(0, np.zeros((H, W), np.float32), np.zeros((H, W), np.uint16)),
    lambda bag: bag.write_frame(0, np.zeros((H, W), np.uint16), np.zeros((H, W), np.uint16), 1.5),
    lambda bag: bag.write_pose(0, [0, 0, 0, 0, 0, 0, 2.0]),
    lambda bag: bag.write_pose(0, [0, 0, np.nan, 0, 0, 0, 1.0]),
])
def test_bag_writer_refuses_bad_frames(tmp_path, bad):
    with pytest.raises(ValueError), SequenceBagWriter(tmp_path / "b.mcap", CAL, SensorModel()) as bag:
        bad(bag)
    assert not (tmp_path / "b.mcap").exists()


def test_bag_writer_refuses_cfa_mismatch(tmp_path):
    with pytest.raises(ValueError, match="CFA"):
        SequenceBagWriter(tmp_path / "b.mcap", CAL, SensorModel(cfa="BGGR"))


def test_topics_json_round_trip_and_errors():
    topics = Topics(image="/left/raw")
    assert Topics.from_json(topics.to_json()) == topics
    assert Topics.from_json({"pose": "/vicon/pose"}).image == "/cam0/image_raw"
    with pytest.raises(ConfigError, match="topics.imag"):
        Topics.from_json({"imag": "/x"})
    with pytest.raises(ConfigError, match="topics.pose"):
        Topics.from_json({"pose": "no_slash"})


@pytest.mark.parametrize("cfa", CFA_PATTERNS)
def test_dng_opens_in_rawpy_with_pattern_and_levels(tmp_path, cfa):
    import rawpy

    sensor = SensorModel(cfa=cfa, black_level=200, white_level=4000)
    mosaic = _mosaic(3, sensor)
    path = tmp_path / "level_050.dng"
    write_dng(path, mosaic, sensor)
    with rawpy.imread(str(path)) as raw:
        np.testing.assert_array_equal(raw.raw_image_visible, mosaic)
        desc = raw.color_desc.decode()
        assert "".join(desc[i] for i in raw.raw_pattern.ravel()) == cfa
        assert list(raw.black_level_per_channel) == [200] * 4
        assert raw.white_level == 4000


def test_exr_opens_with_openexr(tmp_path):
    import OpenEXR

    rgb = np.random.default_rng(0).uniform(0, 2, (H, W, 3)).astype(np.float32)
    path = tmp_path / "light.exr"
    write_exr(path, rgb)
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        channels = exr.channels()
        assert sorted(channels) == ["B", "G", "R"]
        for i, name in enumerate("RGB"):
            assert channels[name].pixels.dtype == np.float32
            np.testing.assert_array_equal(channels[name].pixels, rgb[..., i])
    with pytest.raises(ValueError):
        write_exr(tmp_path / "bad.exr", np.full((2, 2, 3), np.nan, np.float32))
    assert not (tmp_path / "bad.exr").exists()
