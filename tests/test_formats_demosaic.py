"""The one decode path (bag frames and DNG stills): CFA mapping, black/white scaling, encodings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.formats.demosaic import decode_linear
from lightning_pipe.formats.encodings import ENCODINGS, lookup
from lightning_pipe.sensor import CFA_PATTERNS, SensorModel, mosaic


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("cfa", CFA_PATTERNS)
@pytest.mark.parametrize("channel", [0, 1, 2])
def test_pure_colour_scene_keeps_its_colour(cfa, channel, bits):
    black, white = (16, 255) if bits == 8 else (64, 4095)
    rgb = np.full((8, 10, 3), black, dtype=np.uint8 if bits == 8 else np.uint16)
    rgb[..., channel] = white
    out = decode_linear(mosaic(rgb, cfa), lookup(f"bayer_{cfa.lower()}{bits}"), black, white)
    expected = np.zeros(3, np.float32)
    expected[channel] = 1.0
    np.testing.assert_allclose(out, np.broadcast_to(expected, out.shape), atol=1e-6)


def test_colour_and_mono_encodings():
    rgb = np.zeros((4, 6, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 255, 128, 10
    out = decode_linear(rgb, ENCODINGS["rgb8"], 0, 255)
    np.testing.assert_allclose(out[0, 0], [1.0, 128 / 255, 10 / 255], rtol=1e-6)
    out_bgr = decode_linear(rgb[..., ::-1].copy(), ENCODINGS["bgr8"], 0, 255)
    np.testing.assert_array_equal(out_bgr, out)
    mono = np.full((4, 6), 1000, np.uint16)
    np.testing.assert_allclose(decode_linear(mono, ENCODINGS["mono16"], 0, 4000), 0.25)


@settings(max_examples=25, deadline=None)
@given(cfa=st.sampled_from(CFA_PATTERNS), seed=st.integers(0, 2**16),
       black=st.integers(0, 200))
def test_decode_reproduces_smooth_linear_scenes(cfa, seed, black):
    """A constant-colour scene recorded noise-free comes back as itself, within 1 DN."""
    sensor = SensorModel(black_level=black, cfa=cfa)
    colour = np.random.default_rng(seed).uniform(0.0, 1.2, 3)
    linear = np.broadcast_to(colour, (12, 16, 3))
    dn = sensor.to_dn(mosaic(np.ascontiguousarray(linear), cfa), None)
    out = decode_linear(dn, lookup(f"bayer_{cfa.lower()}16"), black, sensor.white_level)
    assert out.dtype == np.float32 and out.min() >= 0.0 and out.max() <= 1.0
    np.testing.assert_allclose(out, np.clip(linear, 0, 1), atol=1.01 / sensor.dn_range)
