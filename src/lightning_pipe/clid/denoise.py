# SPDX-License-Identifier: GPL-3.0-or-later
"""A sensor-noise-aware local (Lee / Wiener) filter for the capture CLID decomposes.

Why: the ambient-ratio head splits the *capture* exactly, A = I·ρ/(ρ + k), so the capture's
sensor noise passes into A and into every relit image. Compared with a real capture at the
target level, whose noise is independent, the prediction then carries twice the noise
variance; at 0 % and in dark scenes that noise is what PSNR and SSIM measure. The sensor
model (shot noise x/full_well plus read noise, per the recording's metadata) says how much
of each pixel's local variance is noise, so a Lee filter removes it where the image is flat
and keeps edges and texture where the local variance exceeds the noise:

    out = μ + max(0, v − σ²(μ)) / v · (I − μ),    μ, v: local mean and variance (box window).

Demosaicing averages neighbouring samples, which lowers the per-pixel noise variance of a
bilinear demosaic to ~0.6 of the raw samples' (``DEMOSAIC_VARIANCE``).
"""

from __future__ import annotations

import numpy as np

from lightning_pipe.sensor import SensorModel

DEMOSAIC_VARIANCE = 0.6
CLIPPED = 0.98


def noise_variance(mean: np.ndarray, sensor: SensorModel) -> np.ndarray:
    """Per-pixel noise variance (linear units²) of a demosaiced capture of brightness ``mean``."""
    fw = float(sensor.full_well_e)
    return DEMOSAIC_VARIANCE * (np.clip(mean, 0.0, None) / fw + (sensor.read_noise_e / fw) ** 2)


def _box(x: np.ndarray, window: int) -> np.ndarray:
    import cv2

    return cv2.blur(x, (window, window), borderType=cv2.BORDER_REFLECT)


def lee_filter(image: np.ndarray, sensor: SensorModel, window: int = 5) -> np.ndarray:
    """Denoised (H, W, 3) linear image; clipped pixels are left as recorded."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 3 or img.shape[-1] != 3:
        raise ValueError(f"image must be (H, W, 3), got {img.shape}")
    if window < 3 or window % 2 == 0:
        raise ValueError(f"window must be odd and >= 3, got {window}")
    mean = _box(img, window)
    var = np.maximum(_box(img * img, window) - mean * mean, 0.0)
    noise = noise_variance(mean, sensor).astype(np.float32)
    gain = np.where(var > 0, np.clip((var - noise) / np.maximum(var, 1e-20), 0.0, 1.0), 0.0)
    out = mean + gain * (img - mean)
    clipped = (img >= CLIPPED).any(axis=-1, keepdims=True)
    return np.where(clipped, img, out).astype(np.float32)


def denoise_decomposition(images: np.ndarray, ambient: np.ndarray, light: np.ndarray,
                          sensor: SensorModel, window: int = 5
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Rescale a decomposition of noisy captures so that it reproduces the denoised ones.

    The network's split (the ambient share of each pixel) is kept; only the image it splits
    changes: A' = A·r, S' = S·r with r = lee(I)/I per channel (per-pixel luminance ratio for
    a one-channel S_F). Clipped and black pixels keep r = 1.
    """
    images = np.asarray(images, dtype=np.float32)
    ratio = np.ones_like(images)
    for b in range(len(images)):
        dn = lee_filter(images[b], sensor, window)
        ok = images[b] > 1e-5
        ratio[b][ok] = dn[ok] / images[b][ok]
    ambient = ambient * ratio
    if light.shape[-1] == 1:
        luma = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
        lum_ratio = (images * ratio) @ luma / np.maximum(images @ luma, 1e-5)
        lum_ratio = np.where(images @ luma > 1e-5, lum_ratio, 1.0)
        light = light * lum_ratio[..., None]
    else:
        light = light * ratio
    return ambient.astype(np.float32), light.astype(np.float32)
