"""Textures (bundled photos, procedural patterns, mip-mapped sampling) and light colours."""

from __future__ import annotations

import numpy as np
import pytest

from lightning_pipe.sim.colour import cct_to_rgb
from lightning_pipe.sim.render import OnboardLight
from lightning_pipe.sim.textures import (
    TEXTURE_NAMES,
    Texture,
    get_texture,
    periodic_noise,
    srgb_to_linear,
)

LUMA = np.array([0.2126, 0.7152, 0.0722])


def test_every_texture_loads_as_linear_power_of_two_rgb():
    for name in TEXTURE_NAMES:
        tex = get_texture(name)
        img = tex.levels[0]
        assert img.ndim == 3 and img.shape[2] == 3, name
        assert all(s & (s - 1) == 0 for s in img.shape[:2]), name
        assert np.isfinite(img).all() and img.min() >= 0 and img.max() <= 1.0 + 1e-6, name
        assert img.std() > 0.005, f"{name} has no texture at all"
        assert tex.levels[-1].shape[0] >= 4 and len(tex.levels) >= 3
    # Painted walls are nearly textureless; photos are not.
    assert get_texture("paint").levels[0].std() < 0.05 < get_texture("brick").levels[0].std()


def test_periodic_noise_tiles_without_a_seam():
    field = periodic_noise(64, np.random.default_rng(0), beta=1.8)
    interior = np.abs(np.diff(field, axis=1)).mean()
    seam = np.abs(field[:, 0] - field[:, -1]).mean()
    assert seam < 2 * interior


def test_sampling_hits_texels_exactly_and_blends_levels():
    rng = np.random.default_rng(0)
    img = rng.random((16, 32, 3)).astype(np.float32)
    tex = Texture(img)
    ys, xs = np.mgrid[0:16, 0:32]
    u = ((xs + 0.5) / 32).ravel()
    v = ((ys + 0.5) / 16).ravel()
    np.testing.assert_allclose(tex.sample(u, v, np.zeros(u.size)), img.reshape(-1, 3), atol=1e-6)
    # Wrap-around: one repeat later is the same texel.
    np.testing.assert_allclose(tex.sample(u + 3, v - 2, np.zeros(u.size)),
                               img.reshape(-1, 3), atol=1e-5)
    # Half-way between level 0 and 1 is the mean of the two samples.
    lo, hi = tex.sample(u, v, np.zeros(u.size)), tex.sample(u, v, np.ones(u.size))
    np.testing.assert_allclose(tex.sample(u, v, np.full(u.size, 0.5)), (lo + hi) / 2, atol=1e-6)
    # Very coarse level of detail is the texture's mean colour (box-filtered pyramid).
    coarse = tex.sample(u, v, np.full(u.size, 50.0))
    assert np.abs(coarse.mean(axis=0) - img.reshape(-1, 3).mean(axis=0)).max() < 0.05


def test_texture_rejects_bad_shapes():
    with pytest.raises(ValueError):
        Texture(np.zeros((12, 16, 3)))
    with pytest.raises(ValueError):
        Texture(np.zeros((16, 16)))
    with pytest.raises(KeyError):
        get_texture("no_such_texture")


def test_srgb_decoding_endpoints():
    np.testing.assert_allclose(srgb_to_linear(np.array([0, 255, 188])), [0.0, 1.0, 0.5], atol=3e-3)


def test_light_colours_by_temperature():
    warm, day, led = cct_to_rgb(2700), cct_to_rgb(6500), OnboardLight().colour
    for c in (warm, day, led):
        assert float(c @ LUMA) == pytest.approx(1.0, rel=1e-5)
    assert warm[0] > warm[1] > warm[2]               # tungsten is orange
    assert np.abs(day / day.mean() - 1).max() < 0.06  # D65-ish daylight is white in sRGB
    assert led[2] > led[0]                           # the LED is slightly blue
    with pytest.raises(ValueError):
        cct_to_rgb(1000)
