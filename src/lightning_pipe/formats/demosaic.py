"""Sensor samples -> linear RGB: the one decoding path for bag frames and DNG stills.

Bayer mosaics are demosaiced bilinearly by OpenCV on the integer samples (the operation
is linear with weights summing to one, so subtracting the black level afterwards is the
same as before), then black-subtracted and divided by ``white - black`` so that 1.0 is the
clipping point, and clipped to [0, 1] as the sensor would have.
"""

from __future__ import annotations

import numpy as np

from lightning_pipe.formats.encodings import Encoding

# OpenCV's short names (COLOR_BayerRG2RGB) are named after the 2nd row's pattern and swap
# R and B on a sensor with red at (0, 0); the long names follow the sensor layout.
_CV_BAYER_TO_RGB = {
    "RGGB": "COLOR_BayerRGGB2RGB",
    "BGGR": "COLOR_BayerBGGR2RGB",
    "GBRG": "COLOR_BayerGBRG2RGB",
    "GRBG": "COLOR_BayerGRBG2RGB",
}


def demosaic(mosaic: np.ndarray, cfa: str) -> np.ndarray:
    """(H, W) uint8/uint16 Bayer mosaic with ``cfa`` at its top-left -> (H, W, 3) RGB, same dtype."""
    import cv2

    if mosaic.ndim != 2:
        raise ValueError(f"a mosaic is 2-D, got shape {mosaic.shape}")
    code = getattr(cv2, _CV_BAYER_TO_RGB[cfa])
    rgb: np.ndarray = cv2.cvtColor(np.ascontiguousarray(mosaic), code)
    return rgb


def to_rgb_samples(pixels: np.ndarray, encoding: Encoding) -> np.ndarray:
    """Samples of any supported encoding -> (H, W, 3) RGB samples of the same integer type."""
    if encoding.cfa is not None:
        return demosaic(pixels, encoding.cfa)
    if encoding.channels == 1:
        return np.repeat(pixels[..., None], 3, axis=-1)
    if encoding.channel_order == "BGR":
        return np.ascontiguousarray(pixels[..., ::-1])
    return pixels


def to_linear(rgb_samples: np.ndarray, black_level: float, white_level: float) -> np.ndarray:
    """Black-subtract, scale by (white - black) and clip to [0, 1] (float32)."""
    scale = 1.0 / float(white_level - black_level)
    out = (rgb_samples.astype(np.float32) - np.float32(black_level)) * np.float32(scale)
    return np.clip(out, 0.0, 1.0, out=out)


def decode_linear(pixels: np.ndarray, encoding: Encoding, black_level: float,
                  white_level: float) -> np.ndarray:
    """Raw samples of ``encoding`` -> (H, W, 3) float32 linear RGB, 1.0 = clipping."""
    return to_linear(to_rgb_samples(pixels, encoding), black_level, white_level)
