"""MCAP bag -> frame table: round trip, association, levels, sensor values, streaming, bad input."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.formats import ros2_msgs
from lightning_pipe.formats.rosbag import PinholeCalibration, SequenceBagWriter, Topics
from lightning_pipe.frames import FrameTable
from lightning_pipe.ingest.sequence import (
    SequenceParams,
    assemble_frames,
    associate_poses,
    ingest_sequence,
    levels_at,
)
from lightning_pipe.sensor import SensorModel, mosaic
from lightning_pipe.trajectory import read_tum

H, W = 24, 32
CAL = PinholeCalibration(W, H, fx=30.0, fy=30.0, cx=16.0, cy=12.0, baseline_m=0.1)
T0 = 1_700_000_000_000_000_000  # realistic epoch stamps: float precision must hold
FRAME_NS = 50_000_000


def colour(i: int, right: bool = False) -> np.ndarray:
    """A distinct constant colour per frame and camera (so order and sides are checkable)."""
    base = np.array([0.1 + 0.02 * i, 0.5 - 0.01 * i, 0.3 + 0.015 * i])
    return base[::-1] if right else base


def frame_dn(i: int, sensor: SensorModel, right: bool = False) -> np.ndarray:
    linear = np.ascontiguousarray(np.broadcast_to(colour(i, right), (H, W, 3)))
    return sensor.to_dn(mosaic(linear, sensor.cfa), None)


def pose(i: float) -> list[float]:
    angle = 0.1 * i
    return [0.5 * i, 0.0, 1.0, 0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]


DEFAULT_SENSOR = SensorModel()


def make_bag(path, frames: int = 5, stereo: bool = True, sensor: SensorModel = DEFAULT_SENSOR,
             pose_every: int = 1, pose_offset_ns: int = 0, levels=None, poses: bool = True,
             record_sensor: bool = True, extra=None):
    with SequenceBagWriter(path, CAL, sensor, stereo=stereo,
                           record_sensor=record_sensor) as bag:
        for i in range(frames):
            stamp = T0 + i * FRAME_NS
            level = None if levels is False else (levels[i] if levels else 0.5)
            bag.write_frame(stamp, frame_dn(i, sensor),
                            frame_dn(i, sensor, right=True) if stereo else None, level)
            if poses and i % pose_every == 0:
                bag.write_pose(stamp + pose_offset_ns, pose(i))
        if extra:
            extra(bag)
    return path


def sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_round_trip_reproduces_linear_images(tmp_path):
    bag = make_bag(tmp_path / "run.mcap", frames=5, levels=[0.0, 0.3, 0.3, 1.0, 0.5])
    out, tum = tmp_path / "frames" / "capture.parquet", tmp_path / "frames" / "gt.tum"
    plan = ingest_sequence(bag, out, tum, SequenceParams(stereo=True))
    table = FrameTable(out)
    assert len(table) == 5 and table.stereo and (table.height, table.width) == (H, W)
    np.testing.assert_array_equal(table.timestamps_ns, T0 + np.arange(5) * FRAME_NS)
    np.testing.assert_allclose(table.levels, [0.0, 0.3, 0.3, 1.0, 0.5], rtol=1e-6)
    np.testing.assert_allclose(table.poses, [pose(i) for i in range(5)], atol=1e-12)
    tolerance = 1.01 / SensorModel().dn_range + 1e-3  # 1 DN + float16 rounding
    for right in (False, True):
        for index, images in table.iter_images(batch_size=2, right=right):
            for i, image in zip(index, images, strict=True):
                np.testing.assert_allclose(image, np.broadcast_to(colour(i, right), image.shape),
                                           atol=tolerance)
    meta = table.metadata
    assert meta["intrinsics"] == {"fx": 30.0, "fy": 30.0, "cx": 16.0, "cy": 12.0}
    assert meta["baseline_m"] == pytest.approx(0.1)
    assert meta["sensor"] == SensorModel().to_json()
    assert meta["encoding"] == "bayer_rggb16" and meta["frames_total"] == 5
    assert meta["frames_dropped_unposed"] == 0 and meta["capture_level"] == pytest.approx(0.3)
    assert meta["source"] == {"path": str(bag), "sha256": sha(bag), "size": bag.stat().st_size}
    assert meta["topics"] == Topics().to_json()
    seconds, poses = read_tum(tum)
    np.testing.assert_allclose(seconds, (T0 + np.arange(5) * FRAME_NS) / 1e9, atol=1e-6)
    np.testing.assert_allclose(poses, table.poses, atol=1e-9)
    assert plan.capture_level == meta["capture_level"]


@pytest.mark.parametrize("encoding,sensor", [
    ("mono16", SensorModel()),
    ("bayer_bggr8", SensorModel(bit_depth=8, black_level=8, white_level=255, cfa="BGGR")),
    ("bayer_gbrg16", SensorModel(cfa="GBRG")),
])
def test_other_encodings_round_trip(tmp_path, encoding, sensor):
    path = tmp_path / "run.mcap"
    with SequenceBagWriter(path, CAL, sensor, stereo=False, encoding=encoding) as bag:
        for i in range(3):
            linear = np.ascontiguousarray(np.broadcast_to(colour(i), (H, W, 3)))
            samples = linear.mean(axis=-1) if encoding.startswith("mono") else \
                mosaic(linear, sensor.cfa)
            bag.write_frame(T0 + i * FRAME_NS, sensor.to_dn(samples, None).astype(
                np.uint8 if encoding.endswith("8") else np.uint16), None, 0.5)
            bag.write_pose(T0 + i * FRAME_NS, pose(i))
    out = tmp_path / "f.parquet"
    ingest_sequence(path, out, None, SequenceParams())
    table = FrameTable(out)
    assert not table.stereo and table.metadata["encoding"] == encoding
    _, images = next(table.iter_images())
    expected = colour(0).mean() if encoding.startswith("mono") else colour(0)
    np.testing.assert_allclose(images[0], np.broadcast_to(expected, (H, W, 3)),
                               atol=1.01 / sensor.dn_range + 1e-3)


def test_rgb8_frames_written_raw(tmp_path):
    path = tmp_path / "run.mcap"
    sensor = SensorModel(bit_depth=8, black_level=0, white_level=255)

    def images(bag):
        for i in range(2):
            rgb = np.zeros((H, W, 3), np.uint8)
            rgb[..., 0] = 200 + i
            bag.write_raw("/cam0/image_raw", "image", {
                "header": ros2_msgs.header(T0 + i * FRAME_NS, "cam0"), "height": H, "width": W,
                "encoding": "bgr8", "is_bigendian": 0, "step": 3 * W + 4,  # padded rows
                "data": np.pad(rgb.reshape(H, 3 * W), ((0, 0), (0, 4))).tobytes()}, T0)
            bag.write_raw("/cam0/camera_info", "camera_info", CAL.camera_info(T0, "cam0"), T0)
            bag.write_pose(T0 + i * FRAME_NS, pose(i))

    make_bag(path, frames=0, stereo=False, sensor=sensor, extra=images)
    out = tmp_path / "f.parquet"
    ingest_sequence(path, out, None, SequenceParams(capture_level=0.7))
    _, got = next(FrameTable(out).iter_images())
    np.testing.assert_allclose(got[1, 0, 0], [0, 0, 201 / 255], atol=1e-3)  # bgr -> rgb
    assert FrameTable(out).metadata["levels_from"] == "params"


def test_mono_request_on_stereo_bag(tmp_path):
    bag = make_bag(tmp_path / "run.mcap", frames=3)
    out = tmp_path / "f.parquet"
    ingest_sequence(bag, out, None, SequenceParams.from_json({"stereo": False}))
    assert not FrameTable(out).stereo


# ------------------------------------------------------------------ association

@settings(max_examples=50, deadline=None)
@given(images=st.lists(st.integers(0, 10**9), min_size=1, max_size=20),
       poses=st.lists(st.integers(0, 10**9), min_size=1, max_size=20, unique=True),
       tolerance=st.integers(0, 10**8))
def test_nearest_association_property(images, poses, tolerance):
    pose_ns = np.sort(np.asarray(poses, dtype=np.int64))
    values = np.column_stack([pose_ns.astype(float), np.zeros((len(pose_ns), 5)),
                              np.ones(len(pose_ns))])
    valid, out = associate_poses(np.asarray(images), pose_ns, values, tolerance)
    for t, ok, row in zip(images, valid, out, strict=True):
        distance = np.abs(pose_ns - t)
        assert ok == (distance.min() <= tolerance)
        if ok:  # the chosen pose is one of the nearest
            assert abs(row[0] - t) == distance.min()
        else:
            assert np.isnan(row).all()


def test_interpolation_between_bracketing_poses():
    pose_ns = np.array([0, 100], dtype=np.int64)
    half = math.sqrt(0.5)
    poses = np.array([[0, 0, 0, 0, 0, 0, 1], [2, 4, 0, 0, 0, half, half]], dtype=float)
    valid, out = associate_poses(np.array([25, 100, 150]), pose_ns, poses, 5,
                                 mode="interpolate", max_gap_ns=100)
    assert valid.tolist() == [True, True, False]
    np.testing.assert_allclose(out[0, :3], [0.5, 1.0, 0.0])
    angle = math.pi / 2 * 0.25  # a quarter of the 90° turn about z
    np.testing.assert_allclose(out[0, 3:], [0, 0, math.sin(angle / 2), math.cos(angle / 2)],
                               atol=1e-12)
    np.testing.assert_allclose(out[1], poses[1])
    valid, _ = associate_poses(np.array([25]), pose_ns, poses, 5, "interpolate", max_gap_ns=99)
    assert not valid[0]


def test_levels_latest_at_or_before():
    got = levels_at(np.array([5, 10, 15, 30]), np.array([10, 20]), np.array([0.2, 0.8]))
    np.testing.assert_array_equal(got[1:], [0.2, 0.2, 0.8])
    assert np.isnan(got[0])


def test_slower_poses_drop_frames_or_interpolate(tmp_path):
    bag = make_bag(tmp_path / "run.mcap", frames=7, pose_every=3)  # poses at frames 0, 3, 6
    out = tmp_path / "f.parquet"
    ingest_sequence(bag, out, None, SequenceParams())
    table = FrameTable(out)
    assert len(table) == 3 and table.metadata["frames_dropped_unposed"] == 4
    np.testing.assert_array_equal(table.table.column("frame_index"), [0, 1, 2])
    ingest_sequence(bag, out, None, SequenceParams.from_json({"pose_association": "interpolate"}))
    table = FrameTable(out)
    assert len(table) == 7 and table.metadata["frames_dropped_unposed"] == 0
    np.testing.assert_allclose(table.poses[1, 0], 0.5, atol=1e-9)  # x = 0.5·i, linear in time


def test_sensor_levels_params_first_then_record(tmp_path):
    bag = make_bag(tmp_path / "run.mcap", frames=2, record_sensor=False)
    with pytest.raises(InputError, match="black_level and white_level unknown"):
        ingest_sequence(bag, tmp_path / "f.parquet", None, SequenceParams())
    assert not (tmp_path / "f.parquet").exists()
    params = SequenceParams.from_json({"sensor": {"black_level": 64, "white_level": 4095}})
    ingest_sequence(bag, tmp_path / "f.parquet", None, params)
    assert FrameTable(tmp_path / "f.parquet").metadata["sensor"]["bit_depth"] == 12
    recorded = make_bag(tmp_path / "rec.mcap", frames=2)
    params = SequenceParams.from_json({"sensor": {"black_level": 0}})
    ingest_sequence(recorded, tmp_path / "g.parquet", None, params)
    sensor = FrameTable(tmp_path / "g.parquet").metadata["sensor"]
    assert sensor["black_level"] == 0 and sensor["white_level"] == 4095


@pytest.mark.parametrize(("name", "text", "needle"), [
    ("black_level", "nan", "is not finite"), ("white_level", "inf", "is not finite"),
    ("full_well_e", "nan", "is not finite"), ("read_noise_e", "x", "is not a number")])
def test_a_recorded_sensor_value_that_is_not_a_finite_number_is_refused(name, text, needle):
    """One line naming the bag and the value, not a traceback or a NaN in the table's JSON."""
    from types import SimpleNamespace

    from lightning_pipe.formats.rosbag import SENSOR_METADATA_NAME
    from lightning_pipe.ingest.sequence import _recorded_sensor

    bag = SimpleNamespace(path="run.mcap", metadata={SENSOR_METADATA_NAME: {name: text}})
    with pytest.raises(InputError, match=f"{name} = '{text}' {needle}"):
        _recorded_sensor(bag)
    with pytest.raises(ValueError, match="finite"):
        SensorModel(full_well_e=math.nan)


def test_an_unchunked_bag_is_read_in_file_order_with_the_same_frames(tmp_path, monkeypatch):
    """rosbag2's noChunking writes no chunk indexes; ordering such a bag by log time would make
    the mcap reader sort all of it in memory, so it is read in file order (found by a review:
    memory grew with the bag), and gives the same table as the chunked bag."""
    import functools

    import mcap_ros2.writer

    from lightning_pipe.formats.rosbag import BagReader

    chunked = make_bag(tmp_path / "chunked.mcap", frames=6)
    monkeypatch.setattr(mcap_ros2.writer, "McapWriter",
                        functools.partial(mcap_ros2.writer.McapWriter, use_chunking=False))
    flat = make_bag(tmp_path / "flat.mcap", frames=6)
    assert BagReader(chunked).indexed and not BagReader(flat).indexed
    for bag in (chunked, flat):
        ingest_sequence(bag, tmp_path / f"{bag.stem}.parquet", None, SequenceParams())
    a, b = FrameTable(tmp_path / "chunked.parquet"), FrameTable(tmp_path / "flat.parquet")
    np.testing.assert_array_equal(a.timestamps_ns, b.timestamps_ns)
    np.testing.assert_array_equal(a.images(list(range(6))), b.images(list(range(6))))


@pytest.mark.parametrize("p3", [0.0, 12.0])
def test_a_right_camera_info_with_a_bad_baseline_is_refused_beside_config_intrinsics(p3):
    """With the intrinsics from config, the right CameraInfo's baseline is checked as it is
    with the bag's own (found by a review: P[3] = 0 silently gave a baseline of -0.0 m)."""
    from types import SimpleNamespace

    from lightning_pipe.ingest.sequence import _given_calibration

    given = {"fx": 100.0, "fy": 100.0, "cx": 16.0, "cy": 12.0, "baseline_m": 0.1}
    right = SimpleNamespace(p=[100.0, 0, 16.0, p3, 0, 100.0, 12.0, 0, 0, 0, 1, 0])
    with pytest.raises(InputError, match=f"P\\[3\\] = {p3} gives baseline"):
        _given_calibration("run.mcap", given, right, 24, 32, stereo=True)
    good = SimpleNamespace(p=[100.0, 0, 16.0, -12.0, 0, 100.0, 12.0, 0, 0, 0, 1, 0])
    assert _given_calibration("run.mcap", given, good, 24, 32, True).baseline_m == pytest.approx(0.12)


def test_level_fallback_and_missing_level(tmp_path):
    bag = make_bag(tmp_path / "run.mcap", frames=2, levels=False)
    with pytest.raises(InputError, match="capture_level"):
        ingest_sequence(bag, tmp_path / "f.parquet", None, SequenceParams())
    ingest_sequence(bag, tmp_path / "f.parquet", None, SequenceParams(capture_level=0.25))
    np.testing.assert_allclose(FrameTable(tmp_path / "f.parquet").levels, 0.25)


# -------------------------------------------------------------------- streaming

def test_assembly_is_lazy_and_bounded():
    """Frames are yielded while messages still stream in: memory is a few frames, not T."""
    consumed = []

    class Msg:
        def __init__(self, stamp):
            self.header = type("Header", (), {"stamp": type("Time", (), {
                "sec": stamp // 10**9, "nanosec": stamp % 10**9})()})()

    def events():
        for i in range(1000):
            for topic in ("/l", "/r"):
                consumed.append(i)
                yield topic, i, Msg(T0 + i)

    stamps = T0 + np.arange(1000)
    frames = assemble_frames(events(), stamps, "/l", "/r", lambda m: np.zeros(1), "bag",
                             max_pending=4)
    for k in range(10):
        index, left, right = next(frames)
        assert index == k and right is not None
    assert len(consumed) <= 2 * 10 + 1
    # A right camera far out of step would need unbounded buffering: refused instead.
    lagging = [("/l", i, Msg(T0 + i)) for i in range(10)] + [("/r", 0, Msg(T0))]
    with pytest.raises(InputError, match="out of step"):
        list(assemble_frames(iter(lagging), T0 + np.arange(10), "/l", "/r",
                             lambda m: np.zeros(1), "bag", max_pending=4))


def test_writer_flushes_every_chunk(tmp_path):
    import pyarrow.parquet as pq

    bag = make_bag(tmp_path / "run.mcap", frames=7)
    out = tmp_path / "f.parquet"
    ingest_sequence(bag, out, None, SequenceParams.from_json({"chunk_frames": 3}))
    groups = pq.ParquetFile(out).metadata
    assert [groups.row_group(g).num_rows for g in range(groups.num_row_groups)] == [3, 3, 1]


# -------------------------------------------------------------------- bad input

def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])


def _corrupt(path):
    """Zero bytes in the middle of the first chunk (where the messages are)."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[0]
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 64] = bytes(64)
    path.write_bytes(bytes(data))


def _odd_size_frame(bag):
    data = np.zeros((H, W + 2), "<u2").tobytes()
    bag.write_raw("/cam0/image_raw", "image", {
        "header": ros2_msgs.header(T0 + 99 * FRAME_NS, "cam0"), "height": H, "width": W + 2,
        "encoding": "bayer_rggb16", "is_bigendian": 0, "step": 2 * (W + 2), "data": data},
        T0 + 99 * FRAME_NS)


def _odd_size_right(bag):
    """A right camera whose images are all 2 rows taller than the left ones."""
    data = np.zeros((H + 2, W), "<u2").tobytes()
    for i in range(3):
        stamp = T0 + i * FRAME_NS
        bag.write_raw("/cam1/image_raw", "image", {
            "header": ros2_msgs.header(stamp, "cam1"), "height": H + 2, "width": W,
            "encoding": "bayer_rggb16", "is_bigendian": 0, "step": 2 * W, "data": data}, stamp)
        bag.write_raw("/cam1/camera_info", "camera_info", CAL.camera_info(stamp, "cam1", True),
                      stamp)


def _unsupported_encoding(bag):
    bag.write_raw("/cam0/image_raw", "image", {
        "header": ros2_msgs.header(T0 + 99 * FRAME_NS, "cam0"), "height": H, "width": W,
        "encoding": "yuv422", "is_bigendian": 0, "step": 2 * W, "data": bytes(2 * W * H)},
        T0 + 99 * FRAME_NS)


BAD_BAGS = {
    "truncated": (dict(), _truncate, "truncated MCAP"),
    "corrupt": (dict(), _corrupt, "corrupt MCAP"),
    "missing image topic": (dict(), None, "no image topic '/nope'.*topics in the bag: "
                                          "/cam0/camera_info"),
    "unsupported encoding": (dict(extra=_unsupported_encoding), None, "unsupported encoding "
                                                                      "'yuv422'"),
    "no poses": (dict(poses=False), None, "no ground-truth pose topic"),
    "poses out of tolerance": (dict(pose_offset_ns=20_000_000), None, "no frame has a pose "
                                                                      "within 5 ms"),
    "frame size mismatch": (dict(extra=_odd_size_frame), None, "mismatched sizes"),
    "left/right size mismatch": (dict(stereo=False, extra=_odd_size_right), None,
                                 "left and right images differ.*mismatched sizes"),
}


@pytest.mark.parametrize("case", list(BAD_BAGS))
def test_bad_bags_fail_cleanly(tmp_path, capsys, case):
    kwargs, damage, message = BAD_BAGS[case]
    bag = make_bag(tmp_path / "run.mcap", frames=3, **kwargs)
    if damage:
        damage(bag)
    before = sha(bag)
    params = {"topics": {"image": "/nope"}} if case == "missing image topic" else {}
    params["stereo"] = True  # the right camera too (the schema's default is mono)
    out, tum = tmp_path / "out" / "capture.parquet", tmp_path / "out" / "gt.tum"
    rc = main(["ingest-sequence", "--bag", str(bag), "--out", str(out), "--gt-tum", str(tum),
               "--params", json.dumps(params)])
    err = capsys.readouterr().err
    assert rc != 0
    assert str(bag) in err
    import re
    assert re.search(message, err), err
    assert not out.exists() and not tum.exists()
    assert not out.parent.exists() or list(out.parent.iterdir()) == []
    assert sha(bag) == before


def test_not_an_mcap_file(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"hello world" * 10)
    with pytest.raises(InputError, match="not an MCAP file"):
        ingest_sequence(path, tmp_path / "f.parquet", None, SequenceParams())


@pytest.mark.parametrize("params,key", [
    ({"tolerance": 5}, "tolerance"),
    ({"association_tolerance_ms": -1}, "association_tolerance_ms"),
    ({"pose_association": "spline"}, "pose_association"),
    ({"topics": {"image": "cam0"}}, "topics.image"),
    ({"sensor": {"black_level": "x"}}, "sensor.black_level"),
    ({"sensor": {"cfa": "RGGB"}}, "sensor.cfa"),
    ({"capture_level": 2}, "capture_level"),
    ({"stereo": "yes"}, "stereo"),
])
def test_bad_params_name_their_key(params, key):
    with pytest.raises(ConfigError) as info:
        SequenceParams.from_json(params)
    assert info.value.key == key


def test_cli_refuses_bad_params_json(tmp_path, capsys):
    bag = make_bag(tmp_path / "run.mcap", frames=1)
    rc = main(["ingest-sequence", "--bag", str(bag), "--out", str(tmp_path / "f.parquet"),
               "--params", "{not json"])
    assert rc != 0 and "params" in capsys.readouterr().err
    assert not (tmp_path / "f.parquet").exists()
