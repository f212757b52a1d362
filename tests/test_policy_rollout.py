"""Rollouts, deployment and reporting: held commands, offline replay, Controller, ONNX,
metrics, the figure and the command line."""

import json

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from test_policy_common import LEVELS, TINY_CLID, tiny_params, write_sequence

from lightning_pipe.cli import main
from lightning_pipe.clid.model import CLIDEncoder
from lightning_pipe.errors import InputError
from lightning_pipe.policy.checkpoint import policy_config, save_policy
from lightning_pipe.policy.controller import Controller, OnnxController, export_onnx
from lightning_pipe.policy.figure import pick_insets, plot_level_traces
from lightning_pipe.policy.metrics import agreement, light_use
from lightning_pipe.policy.model import IlluminationPolicy
from lightning_pipe.policy.preprocess import ImageProblem
from lightning_pipe.policy.rollout import HeldCommand, replay_offline, run_hold_loop
from lightning_pipe.schedules import read_schedule


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    """An untrained but complete policy checkpoint (weights are random, seeded)."""
    torch.manual_seed(0)
    params = tiny_params()
    model = IlluminationPolicy(CLIDEncoder(TINY_CLID), params.num_levels, params.hidden, 0.0)
    with torch.no_grad():
        model.head.mlp[-1].bias.copy_(torch.linspace(0, 0.3, params.num_levels))
    path = tmp_path_factory.mktemp("ckpt") / "policy.pt"
    save_policy(path, model.eval(), policy_config(params, TINY_CLID), {"params": params.to_json()})
    return path


@given(st.lists(st.integers(0, 4), min_size=1, max_size=60), st.integers(1, 6), st.data())
def test_commands_take_effect_after_the_delay_and_hold(choices, interval, data):
    delay = data.draw(st.integers(1, interval))
    params = tiny_params(decision_interval=interval, actuation_delay=delay, initial_level=0.5)
    frames = len(choices)
    seen = []

    def decide(t, in_force):
        seen.append((t, in_force))
        return choices[t]

    schedule, decisions = run_hold_loop(frames, decide, params)
    assert decisions == list(range(0, frames, interval))
    expected = np.full(frames, params.level_index(0.5))
    for t in decisions:
        expected[t + delay:] = choices[t]
    np.testing.assert_array_equal(schedule, expected)
    assert all(schedule[t] == lv for t, lv in seen)  # each decision sees the level in force


def test_held_command_refuses_impossible_timing():
    with pytest.raises(ValueError):
        HeldCommand(0, interval=3, delay=0)


def test_offline_replay_writes_a_schedule_of_the_sequence(tmp_path, policy_file):
    params = tiny_params(decision_interval=4)
    src = write_sequence(tmp_path, "a", frames=17)
    controller = Controller.from_checkpoint(policy_file, params)
    out = tmp_path / "schedules" / "a" / "ilc.parquet"
    schedule = replay_offline(src.decomposition, controller.decide, params, out)
    got = read_schedule(out, params.levels)
    assert len(got) == 17 and got.name == "ilc"
    np.testing.assert_array_equal(got.level_index, schedule)
    np.testing.assert_allclose(got.level, np.asarray(LEVELS, np.float32)[schedule])
    assert got.parameters["decision_frames"] == [0, 4, 8, 12, 16]
    # Levels only change one frame after a decision frame.
    changes = np.flatnonzero(np.diff(got.level_index)) + 1
    assert all((c - 1) % 4 == 0 for c in changes)


def test_replay_refuses_nan_frames(tmp_path, policy_file):
    params = tiny_params(decision_interval=2)
    src = write_sequence(tmp_path, "a", frames=8, nan_frame=4)
    controller = Controller.from_checkpoint(policy_file, params)
    with pytest.raises(InputError, match="frame 4"):
        replay_offline(src.decomposition, controller.decide, params, tmp_path / "ilc.parquet")
    assert not (tmp_path / "ilc.parquet").exists()


def test_replay_decides_at_the_control_rate_whatever_the_frame_rate(tmp_path, policy_file):
    params = tiny_params(decision_interval=2)  # 2 frames of 10 Hz data: 0.2 s
    controller = Controller.from_checkpoint(policy_file, params)
    fast = write_sequence(tmp_path, "fast", frames=9, period_ns=50_000_000)  # 20 Hz
    replay_offline(fast.decomposition, controller.decide, params, tmp_path / "fast.parquet",
                   frame_rate_hz=10.0)
    got = read_schedule(tmp_path / "fast.parquet", params.levels).parameters
    assert got["decision_interval"] == 4 and got["decision_frames"] == [0, 4, 8]
    # 13 Hz: 0.2 s is 2.6 frames; 3 frames would be a 15 % slower control rate.
    odd = write_sequence(tmp_path, "odd", frames=9, period_ns=76_923_077)
    with pytest.raises(InputError, match=r"odd_relit.parquet.*13 Hz"):
        replay_offline(odd.decomposition, controller.decide, params, tmp_path / "odd.parquet",
                       frame_rate_hz=10.0)
    assert not (tmp_path / "odd.parquet").exists()


def test_controller_steps_on_any_size_and_refuses_bad_images(policy_file):
    controller = Controller.from_checkpoint(policy_file)
    rng = np.random.default_rng(0)
    for shape in ((24, 32, 3), (240, 320, 3), (7, 9, 3)):
        level = controller.step(rng.uniform(0, 1, shape).astype(np.float32), 0.5)
        assert level in LEVELS
    with pytest.raises(ImageProblem, match="4 channels"):
        controller.step(np.zeros((24, 32, 4), np.float32), 0.5)
    with pytest.raises(ImageProblem, match="NaN"):
        controller.step(np.full((24, 32, 3), np.nan, np.float32), 0.5)
    with pytest.raises(ValueError, match="previous light level"):
        controller.step(np.zeros((24, 32, 3), np.float32), float("nan"))


def test_onnx_export_matches_torch(tmp_path, policy_file):
    """ONNX Runtime logits agree with torch to 1e-4 (float32, same graph)."""
    info = export_onnx(policy_file, tmp_path / "ilc.onnx")
    assert info["bytes"] > 0
    torch_ctl = Controller.from_checkpoint(policy_file)
    onnx_ctl = OnnxController(tmp_path / "ilc.onnx")
    assert onnx_ctl.levels.tolist() == torch_ctl.levels.tolist()
    rng = np.random.default_rng(1)
    for i in range(5):
        image = rng.uniform(0, 1, (30, 40, 3)).astype(np.float32) * (i + 1) / 5
        prev = float(LEVELS[i % len(LEVELS)])
        np.testing.assert_allclose(onnx_ctl.logits(image, prev), torch_ctl.logits(image, prev),
                                   rtol=1e-4, atol=1e-4)
        assert onnx_ctl.step(image, prev) == torch_ctl.step(image, prev)
    batch = rng.uniform(0, 1, (3, 3, 12, 16)).astype(np.float32)
    prev = np.array([[0.0], [0.5], [1.0]], np.float32)
    np.testing.assert_allclose(onnx_ctl._logits(batch, prev), torch_ctl._logits(batch, prev),
                               rtol=1e-4, atol=1e-4)


def test_metrics_of_schedules():
    a = agreement(np.array([0, 1, 2, 4]), np.array([0, 1, 3, 2]), LEVELS)
    assert a["accuracy"] == 0.5 and a["within_one_level"] == 0.75
    assert np.isclose(a["mean_abs_level_error"], (0.25 + 0.5) / 4)
    use = light_use(np.array([4, 4, 0, 0]), LEVELS, {"slope": 21.3636, "intercept": 9.5455})
    assert use["mean_light_percent"] == 50.0 and np.isclose(use["power_w"], 20.2273)
    with pytest.raises(ValueError):
        agreement(np.array([0]), np.array([0, 1]), LEVELS)


def test_figure_is_written(tmp_path):
    t = np.arange(50) * 0.1
    ilc = np.clip(np.sin(t), 0, 1)
    insets = [(t[i], np.full((12, 16, 3), 40 * (n + 1), np.uint8))
              for n, i in enumerate(pick_insets(ilc, 3))]
    out = plot_level_traces(tmp_path / "fig.png", {"ilc": (t, ilc), "fixed000": (t, 0 * t),
                                                   "fixed100": (t, 0 * t + 1)}, insets, "run")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@given(st.lists(st.floats(0, 1), min_size=0, max_size=30), st.integers(0, 5))
def test_insets_are_distinct_positions_in_time_order(levels, count):
    picked = pick_insets(np.asarray(levels), count)
    assert picked == sorted(set(picked)) and len(picked) <= count
    assert all(0 <= p < len(levels) for p in picked)
    assert len(picked) == min(count, len(levels))


def test_command_line_rollout_and_export(tmp_path, policy_file):
    params = json.dumps(tiny_params().to_json())
    src = write_sequence(tmp_path, "a", frames=9)
    out = tmp_path / "ilc.parquet"
    assert main(["rollout", "--model", str(policy_file), "--decomposition", str(src.decomposition),
                 "--out", str(out), "--params", params]) == 0
    assert len(read_schedule(out)) == 9
    for rate in ("0", "nan", "-3", "ten"):  # a bad --frame-rate-hz: exit 2, nothing written
        with pytest.raises(SystemExit) as exit_:
            main(["rollout", "--model", str(policy_file), "--decomposition",
                  str(src.decomposition), "--out", str(tmp_path / "x.parquet"), "--params",
                  params, "--frame-rate-hz", rate])
        assert exit_.value.code == 2
    assert not (tmp_path / "x.parquet").exists()
    assert main(["rollout", "--model", str(policy_file), "--decomposition", str(src.decomposition),
                 "--out", str(tmp_path / "x.parquet"), "--params", params,
                 "--frame-rate-hz", "13"]) == 2  # 3 frames of 13 Hz data: 2.3 here
    assert not (tmp_path / "x.parquet").exists()
    onnx_path = tmp_path / "ilc.onnx"
    assert main(["export-onnx", "--model", str(policy_file), "--out", str(onnx_path),
                 "--params", params]) == 0
    out2 = tmp_path / "ilc_onnx.parquet"
    assert main(["rollout", "--model", str(onnx_path), "--backend", "onnx", "--decomposition",
                 str(src.decomposition), "--out", str(out2), "--params", params]) == 0
    np.testing.assert_array_equal(read_schedule(out2).level_index, read_schedule(out).level_index)
    # Another level set than the checkpoint's: a clear error, exit 2, nothing written.
    other = json.dumps(tiny_params(levels=[0.0, 1.0]).to_json())
    assert main(["rollout", "--model", str(policy_file), "--decomposition", str(src.decomposition),
                 "--out", str(tmp_path / "x.parquet"), "--params", other]) == 2
    assert not (tmp_path / "x.parquet").exists()
    assert main(["rollout", "--model", str(policy_file), "--decomposition", str(src.decomposition),
                 "--out", str(tmp_path / "x.parquet"), "--params", "{not json"]) == 2
    assert main(["rollout", "--model", str(onnx_path), "--backend", "onnx", "--decomposition",
                 str(src.decomposition), "--out", str(tmp_path / "x.parquet"),
                 "--params", other]) == 2
    assert not (tmp_path / "x.parquet").exists()
