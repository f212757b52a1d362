"""Colours of light sources from their correlated colour temperature (CCT).

The camera is modelled as seeing linear sRGB primaries without white balance, so a warm
tungsten lamp renders orange and daylight renders blue-ish: exactly the colour casts a
fixed-white-balance RAW pipeline records. Chromaticity of the Planckian locus uses the
cubic approximation of Kim et al. (2002), valid for 1667 K - 25000 K.
"""

from __future__ import annotations

import numpy as np

# CIE XYZ -> linear sRGB (D65).
_XYZ_TO_SRGB = np.array([[3.2406, -1.5372, -0.4986],
                         [-0.9689, 1.8758, 0.0415],
                         [0.0557, -0.2040, 1.0570]])
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def planckian_xy(cct_k: float) -> tuple[float, float]:
    """CIE 1931 chromaticity (x, y) of a black body at ``cct_k`` kelvin."""
    t = float(cct_k)
    if not 1667.0 <= t <= 25000.0:
        raise ValueError(f"colour temperature {t} K outside 1667 K .. 25000 K")
    if t <= 4000.0:
        x = -0.2661239e9 / t**3 - 0.2343589e6 / t**2 + 0.8776956e3 / t + 0.179910
    else:
        x = -3.0258469e9 / t**3 + 2.1070379e6 / t**2 + 0.2226347e3 / t + 0.240390
    if t <= 2222.0:
        y = -1.1063814 * x**3 - 1.34811020 * x**2 + 2.18555832 * x - 0.20219683
    elif t <= 4000.0:
        y = -0.9549476 * x**3 - 1.37418593 * x**2 + 2.09137015 * x - 0.16748867
    else:
        y = 3.0817580 * x**3 - 5.87338670 * x**2 + 3.75112997 * x - 0.37001483
    return x, y


def cct_to_rgb(cct_k: float, tint: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> np.ndarray:
    """Linear RGB (3,) of unit luminance for a light of the given CCT, times an optional tint.

    Negative components (outside the sRGB gamut, only for very low CCT) are clipped.
    """
    x, y = planckian_xy(cct_k)
    xyz = np.array([x / y, 1.0, (1.0 - x - y) / y])
    rgb = np.clip(_XYZ_TO_SRGB @ xyz, 0.0, None) * np.asarray(tint, dtype=np.float64)
    return (rgb / float(rgb @ _LUMA)).astype(np.float32)
