"""The closed-loop VirtualRobot and the sensor capture of A + k S."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.sensor import SensorModel, mosaic
from lightning_pipe.sim.robot import VirtualRobot, capture_dn, decode

SENSOR = SensorModel()


@pytest.fixture(scope="module")
def robot() -> VirtualRobot:
    return VirtualRobot("corridor_window", seed=0, width=32, height=24)


def test_noise_free_capture_is_the_clipped_sum(robot: VirtualRobot):
    ambient, light = robot.views(150)[0]
    for k in (0.0, 0.3, 1.0):
        dn = capture_dn(ambient, light, k, SENSOR, rng=None)
        expected = np.clip(mosaic(ambient + np.float32(k) * light, SENSOR.cfa), 0.0, 1.0)
        np.testing.assert_allclose(SENSOR.dn_to_linear(dn), expected, atol=0.5 / SENSOR.dn_range)
        over = mosaic(ambient + np.float32(k) * light, SENSOR.cfa) >= 1.0
        assert np.all(dn[over] == SENSOR.white_level)
        assert np.all(dn[~over] < SENSOR.white_level)
    # The bright end of this corridor saturates at full power.
    assert (capture_dn(ambient, light, 1.0, SENSOR, None) == SENSOR.white_level).any()


def test_noisy_capture_averages_to_the_expectation():
    ambient = np.full((8, 8, 3), 0.2, dtype=np.float32)
    light = np.full((8, 8, 3), 0.3, dtype=np.float32)
    rng = np.random.default_rng(0)
    samples = np.stack([capture_dn(ambient, light, 0.5, SENSOR, rng) for _ in range(400)])
    expected = capture_dn(ambient, light, 0.5, SENSOR, None).astype(float)
    # 0.35 of full well = 1400 e-: shot noise ~37 DN, so the mean of 25600 draws is
    # within ~0.25 DN of the expectation.
    assert abs(samples.mean() - expected.mean()) < 1.0
    assert 30 < samples.std(axis=0).mean() < 45           # noise is really there


@settings(max_examples=25, deadline=None)
@given(k1=st.floats(0.0, 1.0), k2=st.floats(0.0, 1.0), t=st.floats(0.0, 1.0))
def test_capture_is_linear_in_level_below_saturation(k1, k2, t):
    rng = np.random.default_rng(1)
    ambient = rng.uniform(0.0, 0.3, (6, 6, 3)).astype(np.float32)
    light = rng.uniform(0.0, 0.3, (6, 6, 3)).astype(np.float32)
    k = t * k1 + (1 - t) * k2
    lin = [SENSOR.dn_to_linear(capture_dn(ambient, light, v, SENSOR, None)) for v in (k1, k2, k)]
    np.testing.assert_allclose(lin[2], t * lin[0] + (1 - t) * lin[1], atol=1.5 / SENSOR.dn_range)


def test_step_interface_and_frame_contents(robot: VirtualRobot):
    robot.reset()
    assert not robot.done and robot.index == 0 and len(robot) > 100
    f0 = robot.step(0.5)
    f1 = robot.step(0.2)
    assert (f0.index, f1.index, robot.index) == (0, 1, 2)
    assert f1.stamp_ns - f0.stamp_ns == 100_000_000
    assert f0.image.shape == f0.image_right.shape == (24, 32, 3)
    assert f0.mosaic.shape == (24, 32) and f0.mosaic.dtype == np.uint16
    assert f0.image.dtype == np.float32 and f0.image.min() >= 0 and f0.image.max() <= 1
    assert f0.pose.shape == (7,) and np.isclose(np.linalg.norm(f0.pose[3:]), 1.0)
    assert f1.level == 0.2
    # The image is what ingest decodes from the mosaic.
    np.testing.assert_array_equal(f0.image, decode(f0.mosaic, robot.sensor))
    while not robot.done:
        robot.step(1.0)
    with pytest.raises(StopIteration):
        robot.step(0.5)
    robot.reset()
    assert robot.index == 0 and not robot.done
    with pytest.raises(ValueError):
        robot.step(1.5)


def test_same_seed_same_frames_different_seed_different_path():
    a = VirtualRobot("kitchen_loop", seed=3, width=16, height=12)
    b = VirtualRobot("kitchen_loop", seed=3, width=16, height=12)
    c = VirtualRobot("kitchen_loop", seed=4, width=16, height=12)
    fa, fb = a.frame(20, 0.7), b.frame(20, 0.7)
    np.testing.assert_array_equal(fa.mosaic, fb.mosaic)
    np.testing.assert_array_equal(fa.mosaic_right, fb.mosaic_right)
    np.testing.assert_array_equal(a.trajectory.pose7, b.trajectory.pose7)
    assert not np.allclose(a.trajectory.pose7[20], c.trajectory.pose7[20])
    # Noise depends on the frame and level, not on what was commanded before.
    a.step(0.0)
    np.testing.assert_array_equal(a.frame(20, 0.7).mosaic, fa.mosaic)
    assert not np.array_equal(a.frame(20, 0.7).mosaic, a.frame(21, 0.7).mosaic)


def test_rendering_is_cached_per_pose(robot: VirtualRobot):
    first = robot.views(10)
    assert robot.views(10) is first  # sampling another level does not render again
    assert robot.frame(10, 0.0).ambient is first[0][0]


def test_bad_robot_arguments():
    with pytest.raises(KeyError):
        VirtualRobot("no_such_place")
    with pytest.raises(ValueError):
        VirtualRobot("darklab", width=31, height=24)


def test_two_scenarios_with_one_seed_never_share_sensor_noise():
    """The noise seed is the scenario's name and variant: the same seed in two scenarios (a
    sequence without its own seed falls back to the master seed) draws independent noise."""
    from lightning_pipe.sim.robot import VirtualRobot

    noise = []
    for name in ("darklab", "corridor_window"):
        clean = VirtualRobot(name, 0, width=64, height=48, stereo=False, noise=False)
        noisy = VirtualRobot(name, 0, width=64, height=48, stereo=False)
        residual = noisy.frame(3, 0.5).image - clean.frame(3, 0.5).image
        noise.append(residual.ravel() / max(float(residual.std()), 1e-9))
    assert VirtualRobot("darklab", 0, width=64, height=48).noise_seed != \
        VirtualRobot("corridor_window", 0, width=64, height=48).noise_seed
    assert abs(float(np.corrcoef(noise[0], noise[1])[0, 1])) < 0.1


def test_a_sequence_recorded_with_another_cfa_is_ingested_with_it(tmp_path):
    """``sensor.cfa`` of a simulated sequence reaches the bag's encoding (the bag writer once
    defaulted to RGGB and refused any other), and ingest decodes the pattern the bag holds."""
    from lightning_pipe.frames import FrameTable
    from lightning_pipe.ingest.sequence import SequenceParams, ingest_sequence
    from lightning_pipe.sensor import SensorModel
    from lightning_pipe.sim.writers import SequenceSettings, write_sequence

    settings = SequenceSettings(width=64, height=48, stereo=False, frames=2,
                                sensor=SensorModel(cfa="BGGR"))
    summary = write_sequence(tmp_path / "b.mcap", "darklab", 0, np.array([0.5, 0.2]), settings)
    assert summary["frames"] == 2  # a per-frame level array is a schedule, not one level
    ingest_sequence(tmp_path / "b.mcap", tmp_path / "b.parquet", None, SequenceParams())
    table = FrameTable(tmp_path / "b.parquet")
    assert table.metadata["sensor"]["cfa"] == "BGGR"
    assert table.metadata["encoding"] == "bayer_bggr16"
