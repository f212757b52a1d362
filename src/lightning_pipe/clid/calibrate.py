# SPDX-License-Identifier: GPL-3.0-or-later
"""Image-level calibration of CLID's ambient ratio ρ = A/(S_F·C_F), fitted on training scenes.

Why: after fine-tuning, the network's per-image ρ is shrunk towards the middle of the
training range (measured on its own training scenes: mean predicted ambient share 0.27 vs a
true 0.54; scenes with a true share of 0.7–0.9 predicted at 0.20, scenes below 3 % at 0.07),
while its ranking of scenes is informative (logit correlation 0.59). The →0 transitions
depend on nothing but that ratio. A two-parameter linear map of each image's median log ρ,
log ρ̄' = a·log ρ̄ + b, least-squares fitted on the training scenes' true ρ, undoes the
shrinkage; the spatial pattern of ρ inside an image (what the network sees of the light's
falloff and of materials) is kept: ρ' = ρ · exp(log ρ̄' − log ρ̄).

The calibrated split keeps the model's reconstruction T = A + k·S_F·C_F of the capture and
re-divides it: A' = T·ρ'/(ρ' + k), S_F' = T/((ρ' + k)·C_F) (at k = 0 all is ambient).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float64)
CLIPPED = 0.98
EPS = 1e-6


def image_log_rho(ambient: np.ndarray, light: np.ndarray, colour: np.ndarray,
                  capture: np.ndarray | None = None) -> float:
    """Median over (unclipped, lit) pixels of log(lum A / lum(S_F·C_F))."""
    a = np.asarray(ambient, dtype=np.float64) @ LUMA
    s = (np.asarray(light, dtype=np.float64) * np.asarray(colour, dtype=np.float64)) @ LUMA
    ok = (s > EPS) & (a > EPS)
    if capture is not None:
        ok &= ~(np.asarray(capture) >= CLIPPED).any(axis=-1)
    if not ok.any():
        return float("nan")
    return float(np.median(np.log(a[ok] / s[ok])))


def fit_calibration(predicted: Sequence[float], true: Sequence[float]) -> dict[str, float]:
    """Least-squares a, b of true ≈ a·predicted + b (log ρ̄ per image); identity if degenerate."""
    x, y = np.asarray(predicted, dtype=np.float64), np.asarray(true, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.std(x) < 1e-6:
        return {"a": 1.0, "b": 0.0, "scenes": int(len(x))}
    a, b = np.polyfit(x, y, 1)
    r = float(np.corrcoef(x, y)[0, 1])
    return {"a": float(a), "b": float(b), "scenes": int(len(x)), "r": r}


def apply_calibration(ambient: np.ndarray, light: np.ndarray, colour: np.ndarray,
                      levels: np.ndarray, images: np.ndarray,
                      calibration: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Calibrated (A', S_F') for a batch (B, H, W, ·) decomposed from ``images`` at ``levels``."""
    a_cal, b_cal = float(calibration["a"]), float(calibration["b"])
    colour = np.asarray(colour, dtype=np.float32)
    out_a = np.empty_like(ambient)
    out_s = np.empty_like(light)
    for i in range(len(ambient)):
        k = float(levels[i])
        flash = light[i] * colour                      # (H, W, 3)
        if k <= 0:
            out_a[i], out_s[i] = ambient[i], light[i]
            continue
        m = image_log_rho(ambient[i], light[i], colour, images[i])
        if not np.isfinite(m):
            out_a[i], out_s[i] = ambient[i], light[i]
            continue
        factor = np.float32(np.exp(a_cal * m + b_cal - m))
        total = ambient[i] + np.float32(k) * flash
        rho = ambient[i] / np.maximum(flash, EPS) * factor
        new_a = total * rho / (rho + np.float32(k))
        new_flash = total / (rho + np.float32(k))      # S_F·C_F per channel
        # A flash of ~0 (no light) keeps everything ambient.
        dark = flash <= EPS
        new_a = np.where(dark, total, new_a)
        new_flash = np.where(dark, 0.0, new_flash)
        if light.shape[-1] == 1:
            # one channel cannot hold the per-channel split: project S_F' on luminance, then
            # give A' the rest of T, so T = A' + k·S_F'·C_F still holds (wherever A' >= 0)
            out_s[i] = ((new_flash @ LUMA.astype(np.float32))
                        / max(float(colour @ LUMA.astype(np.float32)), EPS))[..., None]
            new_a = np.maximum(total - np.float32(k) * out_s[i] * colour, 0.0)
        else:
            out_s[i] = new_flash / np.maximum(colour, EPS)
        out_a[i] = new_a
    return out_a.astype(np.float32), out_s.astype(np.float32)
