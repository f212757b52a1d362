"""Matching score M: binary-feature maths, the ORB matcher's behaviour, pluggable matchers."""

from __future__ import annotations

import numpy as np
import pytest
from fixtures.scores import write_synthetic_decomposition
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.errors import ConfigError
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.scores.capture import frame_captures
from lightning_pipe.scores.features import (
    BinaryFeatures,
    descriptor_signs,
    hamming_matrix,
    mutual_nearest,
    second_best,
    similarity_matrix,
)
from lightning_pipe.scores.matching import OrbMatcher, build_matcher
from lightning_pipe.sensor import SensorModel

LEVELS = np.array([0.0, 0.2, 0.5, 1.0], np.float32)


def _features(desc: np.ndarray) -> BinaryFeatures:
    return BinaryFeatures(np.zeros((len(desc), 2), np.float32), descriptor_signs(desc))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(0, 2**31 - 1))
def test_hamming_matrix_counts_differing_bits(na, nb, seed):
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 256, (na, 32), dtype=np.uint8)
    b = rng.integers(0, 256, (nb, 32), dtype=np.uint8)
    expected = np.unpackbits(a[:, None, :] ^ b[None, :, :], axis=2).sum(axis=2).astype(int)
    fa, fb = _features(a), _features(b)
    assert np.array_equal(hamming_matrix(fa, fb), expected)
    assert np.array_equal(similarity_matrix(fa, fb), 256 - 2 * expected)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.integers(0, 2**31 - 1))
def test_mutual_nearest_pairs_are_mutual(na, nb, seed):
    sim = np.random.default_rng(seed).random((na, nb))
    rows, cols = mutual_nearest(sim)
    assert len(set(cols.tolist())) == len(cols)
    for i, j in zip(rows, cols, strict=True):
        assert sim[i].argmax() == j and sim[:, j].argmax() == i
    # the global maximum is always mutual
    i, j = np.unravel_index(sim.argmax(), sim.shape)
    assert (i, j) in set(zip(rows.tolist(), cols.tolist(), strict=True))
    runner_up = second_best(sim, rows, cols)
    for r, i in enumerate(rows):
        expected = np.sort(sim[i])[-2] if nb > 1 else -np.inf
        assert runner_up[r] == expected


@pytest.fixture(scope="module")
def wall(tmp_path_factory):
    path = write_synthetic_decomposition(tmp_path_factory.mktemp("m") / "wall.parquet", frames=2,
                                         height=120, width=160, ambient=0.02, light_gain=3.0,
                                         shift=3)
    _, images = next(DecompositionTable(path).iter_relit(LEVELS, 2))
    sensor = SensorModel()
    return (frame_captures(images[0], sensor, 0, 0, LEVELS),
            frame_captures(images[1], sensor, 0, 1, LEVELS))


def test_orb_scores_shape_range_and_structure(wall):
    first, second = wall
    matcher = build_matcher({"nfeatures": 200})
    scores = matcher.score(matcher.encode(first), matcher.encode(second))
    assert scores.shape == (4, 4)
    assert np.all((scores >= 0) & (scores <= 1))
    assert scores[0].max() < 0.02 and scores[:, 0].max() < 0.02  # light off: nothing to match
    assert scores[2, 2] > 0.15  # same moderate level, small pan: many verified matches
    assert scores[2, 2] > 1.5 * scores[3, 3]  # full light over-exposes this wall
    assert scores[2, 2] > 2 * scores[2, 3]  # and a brightness jump hurts matching
    assert matcher.extractions == 8


def test_orb_scores_are_deterministic(wall):
    first, second = wall
    a, b = build_matcher(None), build_matcher(None)
    sa = a.score(a.encode(first), a.encode(second))
    sb = b.score(b.encode(first), b.encode(second))
    assert np.array_equal(sa, sb)


def test_same_image_matches_best(wall):
    first, second = wall
    matcher = OrbMatcher(nfeatures=200)
    f, g = matcher.encode([first[2], second[2]])
    assert matcher.score_pair(f, f) >= 0.8 * len(f) / 200  # nearly every location verified
    assert matcher.score_pair(f, f) > matcher.score_pair(f, g)
    assert matcher.score_pair(f, BinaryFeatures.empty()) == 0.0


def test_essential_geometry_uses_intrinsics(wall):
    first, second = wall
    with pytest.raises(ConfigError, match="intrinsics"):
        build_matcher({"geometry": "essential"})
    matcher = build_matcher({"geometry": "essential"},
                            {"intrinsics": {"fx": 144.0, "fy": 144.0, "cx": 80.0, "cy": 60.0}})
    scores = matcher.score(matcher.encode(first[2:3]), matcher.encode(second[2:3]))
    assert 0.05 < scores[0, 0] <= 1.0


def test_bad_matcher_params_name_the_key():
    with pytest.raises(ConfigError, match="matcher.name"):
        build_matcher({"name": "superglue"})
    with pytest.raises(ConfigError, match="matcher.ratio"):
        build_matcher({"ratio": 1.5})
    with pytest.raises(ConfigError, match="matcher.nfeature"):
        build_matcher({"nfeature": 100})


def test_mast3r_adapter_fails_clearly_without_the_package():
    pytest.importorskip("torch")
    try:
        import mast3r  # noqa: F401
    except ImportError:
        with pytest.raises(ConfigError, match="mast3r is not importable"):
            build_matcher({"name": "mast3r"})
    else:  # pragma: no cover - only where MASt3R is installed
        pytest.skip("mast3r installed: the adapter would load weights")
