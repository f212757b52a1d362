# SPDX-License-Identifier: GPL-3.0-or-later
"""Image-level ρ calibration: identity leaves the split alone, the capture is re-divided
(never changed), the share moves the fitted way, and bad calibrations are refused."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lightning_pipe.clid.calibrate import apply_calibration, fit_calibration, image_log_rho
from lightning_pipe.clid.checkpoint import load_model, save_checkpoint
from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.clid.model import CLIDNet
from lightning_pipe.errors import InputError


def _split(seed: int, channels: int = 3):
    rng = np.random.default_rng(seed)
    ambient = rng.uniform(0.01, 0.3, (2, 12, 16, 3)).astype(np.float32)
    light = rng.uniform(0.05, 0.5, (2, 12, 16, channels)).astype(np.float32)
    colour = np.array([1.05, 1.0, 0.95], np.float32)
    levels = np.array([0.5, 1.0], np.float32)
    images = np.clip(ambient + levels[:, None, None, None] * light * colour, 0, 1)
    return ambient, light, colour, levels, images


@pytest.mark.parametrize("channels", [1, 3])
def test_identity_calibration_keeps_the_split(channels):
    ambient, light, colour, levels, images = _split(0, channels)
    a, s = apply_calibration(ambient, light, colour, levels, images, {"a": 1.0, "b": 0.0})
    np.testing.assert_allclose(a, ambient, rtol=1e-4, atol=1e-6)
    if channels == 3:
        np.testing.assert_allclose(s, light, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("b", [-1.0, 1.0])
def test_calibration_redivides_the_reconstruction(b):
    ambient, light, colour, levels, images = _split(1)
    a, s = apply_calibration(ambient, light, colour, levels, images, {"a": 1.0, "b": b})
    k = levels[:, None, None, None]
    np.testing.assert_allclose(a + k * s * colour, ambient + k * light * colour, rtol=1e-4)
    before = [image_log_rho(ambient[i], light[i], colour) for i in range(2)]
    after = [image_log_rho(a[i], s[i], colour) for i in range(2)]
    # Per channel ρ moves by exactly e^b; the luminance ratio only approximately.
    np.testing.assert_allclose(np.subtract(after, before), b, atol=0.1)


@pytest.mark.parametrize("b", [-1.0, 1.0])
def test_one_channel_calibration_keeps_the_reconstruction(b):
    """S_F of one channel cannot hold a per-channel split; A' takes the rest of T, so the
    reconstruction stays (found by a review: projecting alone changed T by up to 35 %)."""
    ambient, light, colour, levels, images = _split(2, channels=1)
    colour = np.array([1.3, 1.0, 0.7], np.float32)
    a, s = apply_calibration(ambient, light, colour, levels, images, {"a": 1.0, "b": b})
    k = levels[:, None, None, None]
    before = ambient + k * light * colour
    assert s.shape == light.shape and np.all(a >= 0)
    exact = (before - k * s * colour) >= 0
    np.testing.assert_allclose((a + k * s * colour)[exact], before[exact], rtol=1e-4)
    assert exact.mean() > 0.8   # the rest: channels where the luminance S_F alone exceeds T


def test_fit_recovers_a_linear_map():
    x = np.linspace(-3, 3, 20)
    got = fit_calibration(x, 0.5 * x + 1.0)
    assert got["a"] == pytest.approx(0.5) and got["b"] == pytest.approx(1.0)
    assert fit_calibration([1.0, 1.0], [2.0, 3.0]) == {"a": 1.0, "b": 0.0, "scenes": 2}


def test_checkpoint_with_bad_calibration_is_refused(tmp_path):
    model = CLIDNet(ModelConfig(depth=1, base_channels=2))
    save_checkpoint(tmp_path / "ok.pt", model, {"rho_calibration": {"a": 1.0, "b": 0.5}})
    loaded, _ = load_model(tmp_path / "ok.pt")
    assert loaded.rho_calibration == {"a": 1.0, "b": 0.5}
    save_checkpoint(tmp_path / "bad.pt", model, {"rho_calibration": {"a": "x"}})
    with pytest.raises(InputError, match="rho_calibration"):
        load_model(tmp_path / "bad.pt")
    torch.manual_seed(0)
