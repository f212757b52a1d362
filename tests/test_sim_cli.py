"""The simulator's commands: bags, static stills and MIT pairs on disk; bad input refused
before anything is written; directories appear atomically."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lightning_pipe.cli import main
from lightning_pipe.formats.dng import read_dng
from lightning_pipe.formats.exr import read_exr
from lightning_pipe.sim.robot import VirtualRobot

SMALL = {"width": 32, "height": 24, "frames": 3}


def _read_bag(path: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        for _, channel, _, msg in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append(msg)
    out["_metadata"] = [meta]
    return out


def test_sequence_bag_holds_frames_poses_levels(tmp_path: Path):
    bag = tmp_path / "seq.mcap"
    assert main(["simulate-sequence", "--scenario", "darklab", "--out", str(bag), "--seed", "2",
                 "--params", json.dumps({**SMALL, "stereo": True})]) == 0
    topics = _read_bag(bag)
    for name in ("/cam0/image_raw", "/cam1/image_raw", "/cam0/camera_info", "/ground_truth/pose",
                 "/light/level"):
        assert len(topics[name]) == 3, name
    assert "lightning_pipe.sensor" in topics["_metadata"][0]
    image = topics["/cam0/image_raw"][0]
    assert (image.encoding, image.width, image.height) == ("bayer_rggb16", 32, 24)
    assert topics["/light/level"][0].data == pytest.approx(0.5)
    info = topics["/cam1/camera_info"][0]
    assert info.p[3] == pytest.approx(-info.k[0] * 0.12)
    # The bag holds exactly what the robot records (same seed, same noise).
    robot = VirtualRobot("darklab", seed=2, width=32, height=24)
    frame = robot.frame(1, 0.5)
    pixels = np.frombuffer(bytes(topics["/cam0/image_raw"][1].data), "<u2").reshape(24, 32)
    np.testing.assert_array_equal(pixels, frame.mosaic)
    pose = topics["/ground_truth/pose"][1].pose
    np.testing.assert_allclose([pose.position.x, pose.position.y, pose.position.z,
                                pose.orientation.x, pose.orientation.y, pose.orientation.z,
                                pose.orientation.w], frame.pose, atol=1e-12)
    assert topics["/ground_truth/pose"][1].header.stamp.nanosec == frame.stamp_ns % 10**9


def test_reference_levels_share_the_path(tmp_path: Path):
    paths = {}
    for level in ("0.0", "1.0"):
        paths[level] = tmp_path / f"ref{level}.mcap"
        assert main(["simulate-sequence", "--scenario", "tunnel_in", "--level", level,
                     "--out", str(paths[level]), "--params",
                     json.dumps({**SMALL, "stereo": False})]) == 0
    dark, bright = _read_bag(paths["0.0"]), _read_bag(paths["1.0"])
    assert "/cam1/image_raw" not in dark
    for a, b in zip(dark["/ground_truth/pose"], bright["/ground_truth/pose"], strict=True):
        assert a.pose.position.x == b.pose.position.x
    mean = [np.frombuffer(bytes(t["/cam0/image_raw"][0].data), "<u2").mean() for t in (dark, bright)]
    assert mean[1] > mean[0] + 50


@pytest.mark.parametrize("argv, key", [
    (["--scenario", "atlantis"], "scenario"),
    (["--scenario", "darklab", "--level", "1.5"], "level"),
    (["--scenario", "darklab", "--params", '{"width": 33, "height": 24}'], "width"),
    (["--scenario", "darklab", "--params", '{"widht": 32}'], "widht"),
    (["--scenario", "darklab", "--params", '{"sensor": {"black_level": -1}}'], "sensor"),
    (["--scenario", "darklab", "--params", '{"sensor": {"cfa": "XXXX"}}'], "sensor.cfa"),
    (["--scenario", "darklab", "--params", '{"topics": {"image": "nope"}}'], "topics.image"),
    (["--scenario", "darklab", "--params", "[1, 2]"], "params"),
])
def test_bad_sequence_arguments_write_nothing(tmp_path: Path, capsys, argv, key):
    out = tmp_path / "x.mcap"
    assert main(["simulate-sequence", "--out", str(out), *argv]) == 2
    assert key in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_static_scenes_layout_and_ground_truth(tmp_path: Path):
    root = tmp_path / "static"
    assert main(["simulate-static", "--out", str(root), "--count", "2", "--width", "32",
                 "--height", "24", "--params", '{"levels": [0.0, 0.5, 1.0]}']) == 0
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["levels"] == [0.0, 0.5, 1.0] and (manifest["height"], manifest["width"]) == (24, 32)
    assert len(manifest["scenes"]) == 2
    for scene in manifest["scenes"]:
        folder = root / scene
        assert sorted(p.name for p in folder.iterdir()) == [
            "ambient.exr", "level_000.dng", "level_050.dng", "level_100.dng", "light.exr"]
        ambient, light = read_exr(folder / "ambient.exr"), read_exr(folder / "light.exr")
        assert ambient.shape == light.shape == (24, 32, 3) and light.min() >= 0
        raws = [read_dng(folder / f"level_{p:03d}.dng") for p in (0, 50, 100)]
        assert all(r.cfa == "RGGB" and r.mosaic.shape == (24, 32) for r in raws)
        # The recorded stills follow A + k S: the mean signal grows with the level.
        means = [float(r.mosaic.mean()) for r in raws]
        assert means[0] < means[1] < means[2]


def test_static_directory_appears_atomically(tmp_path: Path, monkeypatch):
    import lightning_pipe.sim.writers as writers

    calls = {"n": 0}
    real = writers.write_exr

    def failing(path, rgb):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("disk full")
        real(path, rgb)

    monkeypatch.setattr(writers, "write_exr", failing)
    root = tmp_path / "static"
    with pytest.raises(RuntimeError):
        main(["simulate-static", "--out", str(root), "--count", "3", "--width", "32",
              "--height", "24"])
    assert list(tmp_path.iterdir()) == []


def test_bad_static_and_mit_arguments(tmp_path: Path):
    out = str(tmp_path / "o")
    assert main(["simulate-static", "--out", out, "--count", "0"]) == 2
    assert main(["simulate-static", "--out", out, "--width", "15"]) == 2
    assert main(["simulate-static", "--out", out, "--width", "16", "--height", "12"]) == 2
    assert main(["simulate-static", "--out", out, "--params", '{"levels": [0.333]}']) == 2
    assert main(["simulate-static", "--out", out, "--params", '{"buildings": ["moon"]}']) == 2
    assert main(["simulate-static", "--out", out, "--params", '{"building_fraction": 0.5}']) == 2
    assert main(["simulate-static", "--out", out, "--params", '{"share": [0.5, 1.0]}']) == 2
    assert main(["simulate-static", "--out", out, "--params", '{"distance_m": [0.1, 2]}']) == 2
    assert main(["simulate-mit", "--out", out, "--params", '{"brightness": [2, 1]}']) == 2
    assert main(["simulate-mit", "--out", out, "--mip", "-1"]) == 2
    assert list(tmp_path.iterdir()) == []


def test_mit_pairs(tmp_path: Path):
    root = tmp_path / "mit"
    assert main(["simulate-mit", "--out", str(root), "--count", "2", "--mip", "6",
                 "--params", '{"buildings": ["darklab", "metal_door_entry"], '
                             '"building_fraction": 1.0}']) == 0
    scenes = sorted(p.name for p in root.iterdir() if p.is_dir())
    assert len(scenes) == 2 and all(s.endswith(("darklab", "metal_door_entry")) for s in scenes)
    assert json.loads((root / "manifest.json").read_text())["buildings"] != ["procedural"]
    for scene in scenes:
        ambient = read_exr(root / scene / "dir_0_mip6.exr")
        flash = read_exr(root / scene / "dir_2_mip6.exr")
        assert ambient.shape == (62, 93, 3)              # 4000 // 64, 6000 // 64
        assert (flash >= ambient - 1e-6).all() and (flash - ambient).max() > 0


def test_scenario_listing(capsys):
    assert main(["simulate-scenarios"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) >= 7
    # 15-25 s of walking, plus each inspection stop's time and its braking (<= 2.5 s).
    assert all(150 <= r["frames"] <= 250 + sum(10 * s + 25 for s in r["stops_s"]) for r in rows)
    assert sum(bool(r["stops_s"]) for r in rows) >= 2


def _schedule_file(path: Path, frames: int) -> Path:
    from lightning_pipe.schedules import Schedule, write_schedule

    levels = np.round(np.arange(11) / 10, 1)
    index = np.arange(frames) % len(levels)
    return write_schedule(path, Schedule("oracle", np.arange(frames), np.arange(frames) * 10**8,
                                         index, levels))


def test_replay_covers_a_path_shorter_than_the_frame_cap(tmp_path: Path):
    """`frames` caps the path; a seed whose path ends sooner records fewer frames, and the
    schedule chosen on that recording replays on it (the paper config's corridor_b: 217 of
    225 frames)."""
    robot = VirtualRobot("corridor_window", seed=17, width=16, height=12)
    schedule = _schedule_file(tmp_path / "s.parquet", len(robot))
    bag = tmp_path / "replay.mcap"
    params = {"width": 16, "height": 12, "frames": len(robot) + 8, "stereo": False}
    assert main(["simulate-sequence", "--scenario", "corridor_window", "--seed", "17",
                 "--schedule", str(schedule), "--out", str(bag),
                 "--params", json.dumps(params)]) == 0
    levels = [m.data for m in _read_bag(bag)["/light/level"]]
    np.testing.assert_allclose(levels, (np.arange(len(robot)) % 11) / 10, atol=1e-6)


@pytest.mark.parametrize("offset", [-1, 1])
def test_replay_of_a_schedule_of_another_length_writes_nothing(tmp_path: Path, capsys, offset):
    robot = VirtualRobot("corridor_window", seed=17, width=16, height=12)
    schedule = _schedule_file(tmp_path / "s.parquet", len(robot) + offset)
    bag = tmp_path / "replay.mcap"
    params = {"width": 16, "height": 12, "frames": len(robot) + 8, "stereo": False}
    assert main(["simulate-sequence", "--scenario", "corridor_window", "--seed", "17",
                 "--schedule", str(schedule), "--out", str(bag),
                 "--params", json.dumps(params)]) == 2
    err = capsys.readouterr().err
    assert "s.parquet" in err and f"the run {len(robot)} frames" in err
    assert not bag.exists()
