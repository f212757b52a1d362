"""Closed-loop runs: the bag records what the light was commanded, the loop is causal, and
the figure is made from the run's files. A stand-in robot with the simulator's interface
keeps the test fast and independent of the renderer."""

import json
from dataclasses import dataclass

import numpy as np
import pytest
import torch
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from test_policy_common import LEVELS, TINY_CLID, tiny_params

from lightning_pipe.clid.model import CLIDEncoder
from lightning_pipe.errors import ConfigError
from lightning_pipe.formats.demosaic import decode_linear
from lightning_pipe.formats.encodings import lookup
from lightning_pipe.formats.rosbag import PinholeCalibration
from lightning_pipe.policy.checkpoint import policy_config, save_policy
from lightning_pipe.policy.controller import Controller
from lightning_pipe.policy.model import IlluminationPolicy
from lightning_pipe.policy.online import (
    OnlineRun,
    ThumbnailReservoir,
    figure_from_files,
    read_trace,
    run_online,
)
from lightning_pipe.sensor import SensorModel, mosaic


@dataclass
class _Frame:
    """The fields of ``lightning_pipe.sim.robot.Frame`` the loop uses."""

    stamp_ns: int
    mosaic: np.ndarray
    mosaic_right: None
    pose: np.ndarray
    image: np.ndarray


class FakeRobot:
    """Renders A + k·S of a brightening scene through the RAW sensor, 10 Hz."""

    def __init__(self, frames=23):
        self.sensor = SensorModel()
        self.calibration = PinholeCalibration(32, 24, 30.0, 30.0, 16.0, 12.0)
        self.stereo = False
        self.num_frames = frames
        self.levels_seen: list[float] = []
        self.rng = np.random.default_rng(0)
        self.texture = self.rng.uniform(0.2, 1.0, (24, 32, 3))

    def __len__(self):
        return self.num_frames

    @property
    def done(self):
        return len(self.levels_seen) >= self.num_frames

    def step(self, level):
        t = len(self.levels_seen)
        self.levels_seen.append(level)
        linear = (0.05 + 0.02 * t) * self.texture + level * 0.4 * self.texture
        dn = self.sensor.to_dn(mosaic(linear, "RGGB"), self.rng)
        image = decode_linear(dn, lookup("bayer_rggb16"), self.sensor.black_level,
                              self.sensor.white_level)
        return _Frame(t * 100_000_000, dn, None, np.array([0.1 * t, 0, 0, 0, 0, 0, 1.0]), image)


class Flipper:
    """A controller stand-in that alternates between the darkest and brightest level."""

    def __init__(self):
        self.calls = []

    def decide(self, image, previous_level):
        assert image.ndim == 3 and image.shape[-1] == 3 and image.max() <= 1.0
        self.calls.append(previous_level)
        return 0 if previous_level > 0.5 else len(LEVELS) - 1


def _levels_in_bag(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(message.log_time, decoded.data) for _, _, message, decoded
                in reader.iter_decoded_messages(topics=["/light/level"])]


def test_online_loop_records_the_commanded_level(tmp_path):
    params = tiny_params(decision_interval=5, initial_level=0.5)
    robot, flipper = FakeRobot(23), Flipper()
    run = OnlineRun("fake")
    info = run_online(run, params, flipper, None, tmp_path / "ilc.mcap", tmp_path / "ilc.csv",
                      tmp_path / "insets.npz", robot=robot)
    assert info["frames"] == 23
    trace = read_trace(tmp_path / "ilc.csv")
    np.testing.assert_allclose(trace["level"], robot.levels_seen, atol=1e-4)
    # Decisions at 0, 5, 10, ...; each applies from the next frame (causal).
    expected = [0.5] + [1.0] * 5 + [0.0] * 5 + [1.0] * 5 + [0.0] * 5 + [1.0] * 2
    np.testing.assert_allclose(robot.levels_seen, expected)
    bag_levels = _levels_in_bag(tmp_path / "ilc.mcap")
    assert [round(v, 4) for _, v in bag_levels] == [round(v, 4) for v in expected]
    with np.load(tmp_path / "insets.npz") as npz:
        assert npz["image"].dtype == np.uint8 and len(npz["image"]) == 5


def test_fixed_baseline_and_bad_options(tmp_path):
    params = tiny_params()
    robot = FakeRobot(7)
    run_online(OnlineRun("fake"), params, None, 1.0, tmp_path / "fixed100.mcap",
               tmp_path / "fixed100.csv", robot=robot)
    assert robot.levels_seen == [1.0] * 7
    with pytest.raises(ConfigError, match="fixed-level"):
        run_online(OnlineRun("fake"), params, None, 0.3, tmp_path / "x.mcap", tmp_path / "x.csv",
                   robot=FakeRobot(3))
    assert not (tmp_path / "x.mcap").exists()
    with pytest.raises(ConfigError, match="frames"):
        OnlineRun.from_args("kitchen_loop", 0, {"frames": 0})
    with pytest.raises(ConfigError, match="scenario"):
        OnlineRun.from_args("no_such_place", 0, {})
    with pytest.raises(ConfigError, match="seed"):
        OnlineRun.from_args("kitchen_loop", -1, {})


def test_real_policy_drives_the_loop_and_the_figure_is_drawn(tmp_path):
    torch.manual_seed(0)
    params = tiny_params(decision_interval=4)
    model = IlluminationPolicy(CLIDEncoder(TINY_CLID), params.num_levels, params.hidden, 0.0)
    controller = Controller(model.eval(), params.levels, params.input_width, params.input_height)
    run_online(OnlineRun("fake"), params, controller, None, tmp_path / "ilc.mcap",
               tmp_path / "ilc.csv", tmp_path / "insets.npz", robot=FakeRobot(17))
    for level in (0.0, 1.0):
        name = f"fixed{round(level * 100):03d}"
        run_online(OnlineRun("fake"), params, None, level, tmp_path / f"{name}.mcap",
                   tmp_path / f"{name}.csv", robot=FakeRobot(17))
    out = figure_from_files(tmp_path / "fig.png", {n: tmp_path / f"{n}.csv" for n in
                                                   ("ilc", "fixed000", "fixed100")},
                            tmp_path / "insets.npz", 3, "fake run")
    assert out.stat().st_size > 1000


def test_thumbnail_reservoir_stays_bounded_and_spread():
    res = ThumbnailReservoir(capacity=8)
    for i in range(100):
        res.offer(i, 0.1 * i, 0.5, np.full((24, 32, 3), 0.5, np.float32))
    kept = [item[0] for item in res.items]
    assert len(kept) < 8 and kept == sorted(kept) and kept[0] == 0 and kept[-1] > 50
    assert res.items[0][3].shape == (120, 160, 3)


def test_run_settings_are_the_simulators():
    run = OnlineRun.from_args("kitchen_loop", 3, json.loads('{"frames": 50, "stereo": false}'))
    assert (run.scenario, run.seed, run.settings.frames, run.settings.stereo) == (
        "kitchen_loop", 3, 50, False)


def test_command_line_figure(tmp_path):
    from lightning_pipe.cli import main

    params = tiny_params()
    for level in (0.0, 1.0):
        run_online(OnlineRun("fake"), params, None, level, tmp_path / f"f{level}.mcap",
                   tmp_path / f"f{level}.csv", tmp_path / f"i{level}.npz", robot=FakeRobot(9))
    out = tmp_path / "figures" / "ilc_fake.png"
    assert main(["policy-figure", "--trace", f"fixed000={tmp_path / 'f0.0.csv'}", "--trace",
                 f"fixed100={tmp_path / 'f1.0.csv'}", "--insets", str(tmp_path / "i0.0.npz"),
                 "--out", str(out)]) == 0
    assert out.is_file()
    assert main(["policy-figure", "--trace", "nonsense", "--out", str(out)]) == 2
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    assert main(["policy-figure", "--trace", f"x={tmp_path / 'bad.csv'}", "--out",
                 str(tmp_path / "y.png")]) == 2


def test_the_real_simulator_in_closed_loop_and_ingest_reads_the_bag(tmp_path):
    """rollout-online drives VirtualRobot (tiny size) and the bag ingests like a recording."""
    from lightning_pipe.cli import main
    from lightning_pipe.frames import FrameTable

    params = tiny_params(decision_interval=4)
    torch.manual_seed(0)
    model = IlluminationPolicy(CLIDEncoder(TINY_CLID), params.num_levels, params.hidden, 0.0)
    save_policy(tmp_path / "p.pt", model.eval(), policy_config(params, TINY_CLID), {})
    sim = json.dumps({"width": 48, "height": 32, "frames": 9, "stereo": False})
    bag, trace = tmp_path / "online" / "ilc.mcap", tmp_path / "online" / "ilc_levels.csv"
    assert main(["rollout-online", "--model", str(tmp_path / "p.pt"), "--scenario",
                 "kitchen_loop", "--seed", "1", "--sim-params", sim, "--out", str(bag),
                 "--trace", str(trace), "--summary", str(tmp_path / "online" / "ilc.json"),
                 "--params", json.dumps(params.to_json())]) == 0
    summary = json.loads((tmp_path / "online" / "ilc.json").read_text())
    assert summary["frames"] == 9 and summary["decisions"] == 3
    assert np.isclose(summary["mean_light_percent"], 100 * read_trace(trace)["level"].mean())
    assert main(["ingest-sequence", "--bag", str(bag), "--out", str(tmp_path / "f.parquet")]) == 0
    frames = FrameTable(tmp_path / "f.parquet")
    assert len(frames) == 9
    np.testing.assert_allclose(frames.levels, read_trace(trace)["level"], atol=1e-4)


def test_a_failing_run_leaves_no_bag_and_no_trace(tmp_path):
    from lightning_pipe.errors import InputError
    from lightning_pipe.policy.preprocess import ImageProblem

    class Broken:
        def decide(self, image, previous_level):
            raise ImageProblem("image holds NaN or infinite values")

    with pytest.raises(InputError, match="frame 0"):
        run_online(OnlineRun("fake"), tiny_params(), Broken(), None, tmp_path / "ilc.mcap",
                   tmp_path / "ilc.csv", robot=FakeRobot(5))
    assert list(tmp_path.iterdir()) == []
