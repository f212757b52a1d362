"""The one capture model: every stage sees the same image of frame t at level k, and that
image carries the noise a real capture at k would have."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.capture import (
    capture_dn,
    capture_gray8,
    capture_linear,
    capture_rng,
    extra_variance,
    noise_variance,
    recording_seed,
    relit_capture,
)
from lightning_pipe.imaging import linear_to_gray8
from lightning_pipe.relight import DecompositionTable, decomposition_writer, relight
from lightning_pipe.schedules import Schedule, write_schedule
from lightning_pipe.scores.capture import frame_captures
from lightning_pipe.sensor import SensorModel, mosaic
from lightning_pipe.sim.robot import capture_dn as sim_capture_dn
from lightning_pipe.slam.sources import open_source

SENSOR = SensorModel()
H, W, T = 24, 32, 4
LEVELS = np.array([0.0, 0.5, 1.0], np.float32)


@given(st.floats(0.0, 2.0), st.floats(0.01, 2.0))
@settings(max_examples=60, deadline=None)
def test_extra_variance_is_never_negative(image, source):
    v = extra_variance(np.array([image]), np.array([source]), SENSOR)
    assert v[0] >= 0.0


def test_relit_to_its_own_level_adds_no_noise():
    """Relighting a capture to the level it was recorded at returns it: nothing to add."""
    src = np.linspace(0.0, 0.9, 50)
    assert np.allclose(extra_variance(src, src, SENSOR), 0.0, atol=1e-15)


def test_relit_down_gets_the_variance_of_a_real_capture_at_that_level():
    """A flat grey captured at 50 % and relit to 0 % (a quarter of the light) must be as
    noisy as a real capture of the quarter-bright radiance, not a scaled-down quiet copy."""
    rng = np.random.default_rng(0)
    bright, dim = 0.4, 0.1
    size = (200, 200, 3)
    captured = capture_linear(np.full(size, bright, np.float32), SENSOR, rng)  # the 50 % capture
    relit = captured * (dim / bright)  # what an exact decomposition relit to 0 % gives
    ours = capture_linear(relit, SENSOR, np.random.default_rng(1), source=captured)
    real = capture_linear(np.full(size, dim, np.float32), SENSOR, np.random.default_rng(2))
    scaled_only = np.std(relit[50:-50, 50:-50, 1])
    assert np.std(ours[50:-50, 50:-50, 1]) == pytest.approx(np.std(real[50:-50, 50:-50, 1]),
                                                            rel=0.1)
    assert scaled_only < 0.6 * np.std(real[50:-50, 50:-50, 1])
    assert np.mean(ours) == pytest.approx(dim, rel=0.02)


def test_noise_free_expectation_and_clipping():
    img = np.full((8, 8, 3), 3.0, np.float32)
    out = capture_linear(img, SENSOR, None)
    assert np.all(out == 1.0)  # clipped at white
    assert capture_dn(img, SENSOR, None).max() == SENSOR.white_level
    a = capture_gray8(np.full((8, 8, 3), 0.2, np.float32), SENSOR, capture_rng(0, 3, 0.5))
    b = capture_gray8(np.full((8, 8, 3), 0.2, np.float32), SENSOR, capture_rng(0, 3, 0.5))
    assert np.array_equal(a, b)


def test_simulator_records_through_the_same_model():
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    ambient = np.random.default_rng(0).random((H, W, 3)).astype(np.float32) * 0.2
    light = np.random.default_rng(1).random((H, W, 3)).astype(np.float32)
    got = sim_capture_dn(ambient, light, 0.3, SENSOR, rng_a)
    assert np.array_equal(got, capture_dn(ambient + np.float32(0.3) * light, SENSOR, rng_b))
    assert np.allclose(noise_variance(np.zeros(1), SENSOR),
                       (SENSOR.read_noise_e / SENSOR.full_well_e) ** 2)
    assert mosaic(ambient, SENSOR.cfa).shape == (H, W)


def _decomposition(path, source_sha256=None, **extra):
    rng = np.random.default_rng(0)
    meta = {"intrinsics": {"fx": 30.0, "fy": 30.0, "cx": 15.5, "cy": 11.5},
            "light_colour": [1.0, 0.9, 0.8], "capture_level": 0.5, "sensor": SENSOR.to_json(),
            **extra}
    if source_sha256 is not None:  # as ingest records the bag a frame table came from
        meta["source"] = {"path": "bag.mcap", "sha256": source_sha256, "size": 1}
    with decomposition_writer(path, H, W, meta) as w:
        for i in range(T):
            w.append(frame_index=i, timestamp_ns=1_000_000_000 + i * 100_000_000,
                     ambient=rng.random((H, W, 3)) * 0.2, light=rng.random((H, W, 1)))
    return path


def test_slam_path_and_score_path_see_identical_images(tmp_path):
    """Same frame, level and seed: the SLAM feed and the score caches' candidate agree."""
    dec = _decomposition(tmp_path / "d.parquet")
    table = DecompositionTable(dec)
    index = np.array([0, 2, 1, 2])
    write_schedule(tmp_path / "s.parquet", Schedule(
        "test", table.table.column("frame_index"), table.timestamps_ns, index, LEVELS))
    seed = 7
    src = open_source(decomposition=dec, schedule=tmp_path / "s.parquet")
    slam_frames = np.concatenate([g for _, g in src.iter_gray8(batch_size=3, noise_seed=seed)])
    _, ambient, light = next(table.iter_components(batch_size=T))
    for t in range(T):
        images = relight(ambient[t], light[t], table.light_colour, LEVELS, clip=False)
        source = relight(ambient[t], light[t], table.light_colour, 0.5, clip=False)
        candidates = frame_captures(images, SENSOR, seed, t, LEVELS, source)
        assert np.array_equal(candidates[index[t]].gray8(0), slam_frames[t])
        direct = relit_capture(ambient[t], light[t], table.light_colour, float(LEVELS[index[t]]),
                               0.5, SENSOR, capture_rng(seed, t, float(LEVELS[index[t]])))
        assert np.array_equal(linear_to_gray8(direct), slam_frames[t])


def test_a_denoised_decomposition_counts_as_noise_free():
    from lightning_pipe.capture import decomposition_capture_level

    assert decomposition_capture_level({"capture_level": 0.5}) == 0.5
    assert decomposition_capture_level({"capture_level": 0.5, "clid_denoise_window": 5}) is None
    assert decomposition_capture_level({"capture_level": 0.5, "clid_denoise_window": None}) == 0.5


@pytest.mark.parametrize("level", [0.0, 0.3, 1.0])
def test_relit_frames_and_recordings_never_share_noise(level):
    """The simulator's recording of frame t at k and a frame relit to k draw different
    noise (at 0 % both level keys are 0, and the streams once coincided)."""
    from lightning_pipe.sim.robot import noise_rng

    for draw in (0, 1):
        relit = capture_rng(7, 12, level, draw).standard_normal(64)
        recorded = noise_rng(7, 12, level, draw).standard_normal(64)
        assert abs(np.corrcoef(relit, recorded)[0, 1]) < 0.5
    np.testing.assert_array_equal(capture_rng(7, 12, level).standard_normal(8),
                                  capture_rng(7, 12, level).standard_normal(8))


def test_noise_added_to_a_dark_relit_frame_is_not_clipped_at_black():
    """Relit down from a dim capture, the added read noise keeps its negative half down to
    DN 0, as a real capture (SensorModel.to_dn) keeps it: the mean DN stays the signal's."""
    rng = np.random.default_rng(0)
    source = capture_linear(np.full((256, 256, 3), 0.004, np.float32), SENSOR, rng)
    image = 0.1 * source
    dn = capture_dn(image, SENSOR, capture_rng(0, 1, 0.0), source).astype(np.float64)
    expected = float(mosaic(image, SENSOR.cfa).mean()) * SENSOR.dn_range + SENSOR.black_level
    assert dn.mean() == pytest.approx(expected, abs=0.3)  # clipping first: +1.3 DN
    real = SENSOR.to_dn(mosaic(image, SENSOR.cfa), capture_rng(0, 1, 0.0)).astype(np.float64)
    assert dn.std() == pytest.approx(real.std(), rel=0.1)


def test_capture_refuses_nan_and_sensor_refuses_impossible_bit_depths():
    image = np.full((4, 4, 3), 0.2, np.float32)
    image[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        capture_dn(image, SENSOR, None)
    with pytest.raises(ValueError, match="bit_depth"):
        SensorModel(bit_depth=20, white_level=100_000)  # DNs would wrap in uint16
    with pytest.raises(ValueError, match="integer"):
        SensorModel(bit_depth=12.0)  # type: ignore[arg-type]


def test_the_sensor_decodes_as_ingest_does():
    """SensorModel.dn_to_linear is ingest's decoder, to the bit."""
    from lightning_pipe.formats.demosaic import to_linear

    dn = np.random.default_rng(3).integers(0, 4096, (6, 8, 3)).astype(np.uint16)
    np.testing.assert_array_equal(SENSOR.dn_to_linear(dn),
                                  to_linear(dn, SENSOR.black_level, SENSOR.white_level))


@given(st.integers(0, 2**32 - 1), st.text("0123456789abcdef", min_size=64, max_size=64))
@settings(max_examples=50, deadline=None)
def test_recording_seed_is_the_recordings_own_and_a_valid_seed(seed, digest):
    meta = {"source": {"sha256": digest}}
    joined = recording_seed(seed, meta)
    assert 0 <= joined < 2**60
    assert joined == recording_seed(seed, {**meta, "capture_level": 0.5})  # only the source
    assert joined != recording_seed(seed, {"source": {"sha256": digest[::-1] + "0"}})
    assert recording_seed(seed, {}) == seed  # a synthetic table keeps the master seed


def test_two_sequences_never_share_capture_noise(tmp_path):
    """Frame t at level k of two recordings: independent noise on the SLAM path, and the seed
    SLAM draws with is the one the score caches draw with (a review measured a correlation of
    0.998 between two sequences when the seed was the master seed alone)."""
    from lightning_pipe.slam.runner import capture_noise_seed

    noise = []
    for name, digest in (("a", "1" * 64), ("b", "2" * 64)):
        dec = _decomposition(tmp_path / f"{name}.parquet", digest)
        table = DecompositionTable(dec)
        write_schedule(tmp_path / f"{name}_s.parquet", Schedule(
            "t", table.table.column("frame_index"), table.timestamps_ns,
            np.zeros(T, int), LEVELS))
        src = open_source(decomposition=dec, schedule=tmp_path / f"{name}_s.parquet")
        seed = capture_noise_seed(src, {"sensor_noise": True, "seed": 0})
        assert seed == recording_seed(0, table.metadata) != 0
        noisy = np.concatenate([im for _, im in src.iter_linear(noise_seed=seed)])
        clean = np.concatenate([im for _, im in src.iter_linear(noise_seed=None)])
        noise.append((noisy - clean).ravel())
    assert abs(np.corrcoef(noise[0], noise[1])[0, 1]) < 0.1


def test_the_score_cache_draws_with_the_recordings_seed(tmp_path, monkeypatch):
    import lightning_pipe.scores.cache as cache
    from lightning_pipe.scores.matching import build_matcher
    from lightning_pipe.scores.utility import build_scorer

    class Seen(Exception):  # stop at the first capture: only its seed is asked about
        pass

    def spy(images, sensor, seed, *args, **kwargs):
        raise Seen(seed)

    dec = DecompositionTable(_decomposition(tmp_path / "d.parquet", "3" * 64, noise_free=True))
    monkeypatch.setattr(cache, "frame_captures", spy)
    with pytest.raises(Seen) as seen:
        cache.compute_chunk(dec, LEVELS, build_scorer(None), build_matcher(None), SENSOR, 5, 0,
                            T, progress=False)
    assert seen.value.args[0] == recording_seed(5, dec.metadata) != 5
