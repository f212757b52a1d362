"""The fixed camera response from linear sensor values to 8-bit images.

Exposure is fixed and there is no auto-gain anywhere: every consumer of 8-bit images
(feature scorers, matchers, SLAM) sees linear values through this one response curve.
"""

from __future__ import annotations

import numpy as np

GAMMA = 1.0 / 2.2
LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


def linear_to_gray8(linear: np.ndarray) -> np.ndarray:
    """(..., H, W, 3) linear in [0, 1] -> (..., H, W) uint8 through luminance and gamma 2.2."""
    y = np.clip(np.asarray(linear, dtype=np.float32) @ LUMA, 0.0, 1.0)
    gray: np.ndarray = np.rint(255.0 * y**GAMMA).astype(np.uint8)
    return gray


def linear_to_rgb8(linear: np.ndarray) -> np.ndarray:
    """(..., H, W, 3) linear -> uint8 RGB with the same gamma (for figures)."""
    x = np.clip(np.asarray(linear, dtype=np.float32), 0.0, 1.0)
    rgb: np.ndarray = np.rint(255.0 * x**GAMMA).astype(np.uint8)
    return rgb


def mean_intensity(linear: np.ndarray) -> float:
    """Mean linear luminance, the 'image intensity' of the paper's sequence check."""
    return float(np.mean(np.asarray(linear, dtype=np.float32) @ LUMA))
