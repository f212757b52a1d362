# SPDX-License-Identifier: GPL-3.0-or-later
"""The noise-aware Lee filter: removes sensor noise on flat areas, keeps edges, and a
rescaled decomposition still sums to the (denoised) capture."""

from __future__ import annotations

import numpy as np
import pytest

from lightning_pipe.capture import capture_linear
from lightning_pipe.clid.denoise import denoise_decomposition, lee_filter
from lightning_pipe.sensor import SensorModel


def _noisy(clean: np.ndarray, sensor: SensorModel, seed: int) -> np.ndarray:
    return capture_linear(clean, sensor, np.random.default_rng(seed))


@pytest.mark.parametrize("level", [0.003, 0.02, 0.2])
def test_flat_noise_is_reduced(level):
    sensor = SensorModel()
    clean = np.full((40, 48, 3), level, np.float32)
    noisy = _noisy(clean, sensor, 0)
    out = lee_filter(noisy, sensor)
    assert np.mean((out - clean) ** 2) < 0.3 * np.mean((noisy - clean) ** 2)


def test_edges_and_clipped_pixels_are_kept():
    sensor = SensorModel()
    step = np.zeros((20, 20, 3), np.float32)
    step[:, 10:] = 0.6
    step[:3, :3] = 1.0
    out = lee_filter(step, sensor)
    np.testing.assert_allclose(out[:, :8], step[:, :8], atol=2e-3)
    np.testing.assert_allclose(out[:, 12:], step[:, 12:], atol=2e-3)
    assert (out[:3, :3] == 1.0).all()


@pytest.mark.parametrize("channels", [1, 3])
def test_rescaled_split_sums_to_the_denoised_capture(channels):
    sensor = SensorModel()
    rng = np.random.default_rng(1)
    image = _noisy(rng.uniform(0.05, 0.3, (1, 16, 16, 3)).astype(np.float32)[0], sensor, 2)[None]
    share = rng.uniform(0.1, 0.9, (1, 16, 16, 1)).astype(np.float32)
    ambient = image * share
    light = (image * (1 - share)) / 0.5  # colour 1, level 0.5
    if channels == 1:
        light = light.mean(axis=-1, keepdims=True)
    a, s = denoise_decomposition(image, ambient, light, sensor)
    assert a.shape == ambient.shape and s.shape == light.shape
    # The network's split (ambient share per pixel) is unchanged; only the image changes.
    denoised = lee_filter(image[0], sensor)[None]
    ok = (image > 1e-3) & (denoised > 1e-3)
    np.testing.assert_allclose((a / np.maximum(denoised, 1e-9))[ok], (share * np.ones(3))[ok],
                               rtol=1e-3)
    if channels == 3:
        np.testing.assert_allclose(a + 0.5 * s, lee_filter(image[0], sensor)[None], atol=1e-5)


def test_bad_window_is_refused():
    with pytest.raises(ValueError, match="window"):
        lee_filter(np.zeros((8, 8, 3), np.float32), SensorModel(), window=4)
