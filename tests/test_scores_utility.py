"""Image utility: captures as the sensor records them, the weight-free M_feat, pluggable scorers."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest
from fixtures.scores import write_synthetic_decomposition
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lightning_pipe.capture import capture_gray8 as record_gray8
from lightning_pipe.capture import capture_linear as record_linear
from lightning_pipe.errors import ConfigError
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.scores.capture import Capture, frame_captures
from lightning_pipe.scores.utility import FeatureStabilityScorer, build_scorer, m_feat
from lightning_pipe.sensor import SensorModel

H, W = 120, 160
LEVELS = np.round(np.linspace(0, 1, 11), 1)


def _relit(tmp_path, name, **kwargs) -> np.ndarray:
    """(K, H, W, 3) relit images of frame 0 of a synthetic wall."""
    path = write_synthetic_decomposition(tmp_path / f"{name}.parquet", frames=1, height=H,
                                         width=W, **kwargs)
    _, images = next(DecompositionTable(path).iter_relit(LEVELS, 1))
    return images[0]


def _utilities(images: np.ndarray, seed: int = 0) -> np.ndarray:
    return build_scorer(None).utility(frame_captures(images, SensorModel(), seed, 0, np.linspace(0, 1, len(images))))


def test_recording_is_seeded_noisy_and_clipped():
    sensor = SensorModel()
    img = np.full((16, 16, 3), 0.05, np.float32)
    a = record_gray8(img, sensor, np.random.default_rng(1))
    b = record_gray8(img, sensor, np.random.default_rng(1))
    c = record_gray8(img, sensor, np.random.default_rng(2))
    assert a.dtype == np.uint8 and a.shape == (16, 16)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.std() > 0.5  # shot noise visible at low light
    bright = record_linear(np.full((8, 8, 3), 3.0, np.float32), sensor, np.random.default_rng(0))
    assert np.all(bright == 1.0)  # clipped at the white level


def test_recording_keeps_colour_through_the_cfa():
    red = np.zeros((8, 8, 3), np.float32)
    red[..., 0] = 0.5
    out = record_linear(red, SensorModel(), None)
    assert np.allclose(out[2:-2, 2:-2, 0], 0.5, atol=2e-3)
    assert np.allclose(out[2:-2, 2:-2, 1:], 0.0, atol=2e-3)


def test_capture_draws_are_independent_and_cached():
    img = np.full((16, 16, 3), 0.05, np.float32)
    cap = Capture(img, SensorModel(), seed=3, frame_index=7, level=0.2)
    assert cap.gray8(0) is cap.gray8(0)
    assert not np.array_equal(cap.gray8(0), cap.gray8(1))
    again = Capture(img, SensorModel(), seed=3, frame_index=7, level=0.2)
    assert np.array_equal(cap.gray8(1), again.gray8(1))


def test_m_feat_is_mean_r_times_mean_q_squared():
    r = np.array([[0.2, 0.6]])
    q = np.array([[1.0, 0.0]])
    assert m_feat(r, q) == pytest.approx(0.4 * 0.25)
    assert m_feat(np.zeros(0), np.zeros(0)) == 0.0


def test_dark_images_score_low(tmp_path):
    images = _relit(tmp_path, "dark", ambient=0.002, light_gain=1.5)
    u = _utilities(images)
    assert np.all((u >= 0) & (u <= 1))
    assert u[0] < 0.01  # light off in a dark room: nothing repeatable
    assert u[6] > 5 * max(u[0], 0.005)  # lit, the same wall scores far higher


def test_large_clipped_region_scores_lower_than_moderate(tmp_path):
    # A reflective panel over two thirds of the view saturates once the light is up.
    images = _relit(tmp_path, "glare", ambient=0.02, light_gain=1.0,
                    specular=(0, 0, 2 * W // 3, H), specular_gain=20.0)
    u = _utilities(images)
    best = int(np.argmax(u))
    assert 0 < best < 5
    assert u[10] < 0.5 * u[best]
    assert np.mean(images[10] >= 1.0) > 0.5  # most of the full-light frame is clipped


def test_scorer_is_deterministic(tmp_path):
    images = _relit(tmp_path, "det", ambient=0.02, light_gain=1.5)[[3, 7]]
    assert np.array_equal(_utilities(images, seed=5), _utilities(images, seed=5))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 2.0))
def test_utility_is_in_unit_interval(seed, gain):
    rng = np.random.default_rng(seed)
    img = (rng.random((64, 64, 3)) * gain).astype(np.float32)
    scorer = FeatureStabilityScorer(cell=8)
    u = scorer.utility([Capture(img, SensorModel(), seed, 0, 0)])
    assert u.shape == (1,) and 0.0 <= u[0] <= 1.0


def test_bad_scorer_params_name_the_key():
    with pytest.raises(ConfigError, match="scorer.name"):
        build_scorer({"name": "nope"})
    with pytest.raises(ConfigError, match="scorer.cell"):
        build_scorer({"cell": 0})
    with pytest.raises(ConfigError, match="scorer.celll"):
        build_scorer({"celll": 8})


def test_image_too_small_for_the_grid_is_a_config_error():
    cap = Capture(np.zeros((24, 32, 3), np.float32), SensorModel(), 0, 0, 0)
    with pytest.raises(ConfigError, match="cell"):
        build_scorer(None).utility([cap])


def test_learned_maps_scorer_plugs_in_by_entry_point(monkeypatch):
    module = types.ModuleType("fake_r2d2_like")
    seen = {}

    def factory(scale=1.0):
        def maps(rgb8):
            seen["shape"], seen["dtype"] = rgb8.shape, rgb8.dtype
            return np.full(rgb8.shape[:2], 0.5 * scale), np.full(rgb8.shape[:2], 0.5)
        return maps

    module.factory = factory
    monkeypatch.setitem(sys.modules, "fake_r2d2_like", module)
    scorer = build_scorer({"name": "maps", "entry_point": "fake_r2d2_like:factory",
                           "options": {"scale": 2.0}})
    cap = Capture(np.full((16, 20, 3), 0.3, np.float32), SensorModel(), 0, 0, 0)
    assert scorer.utility([cap])[0] == pytest.approx(1.0 * 0.25)
    assert seen == {"shape": (16, 20, 3), "dtype": np.uint8}
    assert scorer.params()["entry_point"] == "fake_r2d2_like:factory"


def test_learned_scorers_fail_clearly_when_absent(tmp_path):
    with pytest.raises(ConfigError, match="cannot import 'no_such_scorer_pkg'"):
        build_scorer({"name": "maps", "entry_point": "no_such_scorer_pkg:load"})
    with pytest.raises(ConfigError, match="entry_point"):
        build_scorer({"name": "maps"})
    with pytest.raises(ConfigError, match="scorer.weights"):
        build_scorer({"name": "r2d2", "weights": str(tmp_path / "missing.pt")})
    weights = tmp_path / "w.pt"
    weights.write_bytes(b"x")
    with pytest.raises(ConfigError, match="scorer.repo"):
        build_scorer({"name": "r2d2", "weights": str(weights), "repo": str(tmp_path)})


@given(st.lists(st.tuples(st.floats(0, 50), st.floats(0, 50)), min_size=0, max_size=12),
       st.lists(st.tuples(st.floats(0, 50), st.floats(0, 50)), min_size=0, max_size=12),
       st.floats(0.5, 5.0))
def test_repeatability_uses_the_exact_radius(points, others, radius):
    """A corner is repeatable when a re-recorded one lies within ``radius`` (by distance,
    not a dilated pixel mask, which reached √5 px at radius 1.5)."""
    from lightning_pipe.scores.utility import has_neighbour_within

    p = np.asarray(points, np.float64).reshape(-1, 2)
    o = np.asarray(others, np.float64).reshape(-1, 2)
    nearest = [float(np.min(np.hypot(*(o - q).T))) if len(o) else np.inf for q in p]
    got = has_neighbour_within(p, o, radius)
    for d, g in zip(nearest, got, strict=True):
        if abs(d - radius) > 1e-9:  # on the circle itself, rounding decides
            assert g == (d <= radius)
    assert not has_neighbour_within(np.array([[0.0, 0.0]]), np.array([[2.0, 1.0]]), 1.5)[0]


def test_a_plugged_in_scorer_is_recorded_by_its_package_version():
    from importlib.metadata import version

    from lightning_pipe.scores.utility import distribution_version

    assert distribution_version("numpy.linalg") == version("numpy")
    assert distribution_version("no_such_module_anywhere") is None
