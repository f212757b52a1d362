# SPDX-License-Identifier: GPL-3.0-or-later
"""Left-right consistent decompositions of a stereo pair.

Why: CLID splits each camera's capture into ambient A and onboard light S_F on its own, and
its errors differ between the two views. Relit to a level away from the capture's, the two
views then differ photometrically where the real cameras would not, and stereo ORB-SLAM3
pays for it: on corridor_window, stereo pairs of relit frames gave 0.29–0.35 m WRMSE,
captured pairs 0.10–0.15, and a relit left with a captured right 0.51–0.70
(docs/oracle.md, "Relit against captured").

Physics says the two views must agree. The onboard light's irradiance at a surface point does
not depend on which camera looks at it, and neither does the ambient's; for a diffuse surface
the radiance each camera sees is the same, so the *flash share* of a point, Φ / I with
Φ = k·S_F·C_F the onboard light's contribution and I = A + Φ the capture, is a property of
the point. This module measures where each right-camera pixel lies in the left image (semi-
global block matching on the captures), carries the left decomposition's flash share over,
and re-splits the right capture with it. The right capture is kept exactly (A' + Φ' = I_R),
A' stays non-negative, and pixels without a trusted match (occlusions, the image border,
textureless areas) keep the right decomposition's own split.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightning_pipe.errors import ConfigError
from lightning_pipe.imaging import LUMA

EPS = 1e-6


@dataclass(frozen=True)
class StereoMatch:
    """Block-matching settings (OpenCV StereoSGBM) for the right-to-left correspondence."""

    max_disparity: int = 64       # pixels; f·b / Z: 240 px · 0.12 m reaches 0.45 m
    block: int = 5

    def __post_init__(self) -> None:
        key = "clid.relight.stereo_consistent"
        if self.max_disparity < 16 or self.max_disparity % 16:
            raise ConfigError(f"{key}.max_disparity",
                              f"must be a positive multiple of 16, got {self.max_disparity}")
        if self.block < 1 or self.block % 2 == 0:
            raise ConfigError(f"{key}.block", f"must be a positive odd number, got {self.block}")

    def fits(self, width: int) -> bool:
        """Whether frames ``width`` px wide leave the matcher columns to search (OpenCV's
        StereoSGBM asserts width - max_disparity > block / 2)."""
        return width - self.max_disparity > self.block // 2


def _sgbm(left8: np.ndarray, right8: np.ndarray, match: StereoMatch) -> np.ndarray:
    import cv2

    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=match.max_disparity,
                                 blockSize=match.block, P1=8 * match.block ** 2,
                                 P2=32 * match.block ** 2, disp12MaxDiff=1,
                                 uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM)
    raw = sgbm.compute(np.ascontiguousarray(left8), np.ascontiguousarray(right8))
    disparity = raw.astype(np.float32) / 16.0
    disparity[raw <= 0] = np.nan          # unmatched (and zero disparity: points at infinity)
    return disparity


def right_view_disparity(left8: np.ndarray, right8: np.ndarray,
                         match: StereoMatch = StereoMatch()) -> np.ndarray:
    """(H, W) disparity in right-image coordinates: right pixel x sees left pixel x + d.

    NaN where no match passed SGBM's uniqueness and left-right checks. Mirroring both images
    turns the right view into the reference view of an ordinary left-reference matcher.
    """
    if left8.shape != right8.shape or left8.ndim != 2:
        raise ValueError(f"need two (H, W) grey images, got {left8.shape} and {right8.shape}")
    if not match.fits(left8.shape[1]):
        raise ValueError(f"{left8.shape[1]} px is too narrow for {match.max_disparity} px of "
                         f"disparity (block {match.block})")
    mirrored = _sgbm(right8[:, ::-1], left8[:, ::-1], match)
    return np.ascontiguousarray(mirrored[:, ::-1])


def flash_contribution(light: np.ndarray, colour: np.ndarray, level: float) -> np.ndarray:
    """Φ = level · S_F · C_F, (H, W, 3), for S_F of one or three channels."""
    return np.float32(level) * np.asarray(light, np.float32) * np.asarray(colour, np.float32)


def flash_share(ambient: np.ndarray, light: np.ndarray, colour: np.ndarray,
                level: float) -> np.ndarray:
    """Φ / (A + Φ) per pixel and channel, in [0, 1] (0 where the capture is black)."""
    phi = flash_contribution(light, colour, level)
    total = np.asarray(ambient, np.float32) + phi
    return np.where(total > EPS, phi / np.maximum(total, EPS), 0.0).astype(np.float32)


def warp_left_to_right(values: np.ndarray, disparity_right: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Left-image values seen from the right camera: out[y, x] = values[y, x + d(y, x)].

    Returns the warped (H, W, C) values and the (H, W) mask of pixels that had a match
    inside the left image (bilinear sampling along the row).
    """
    import cv2

    h, w = disparity_right.shape
    xs = np.arange(w, dtype=np.float32)[None, :] + disparity_right
    valid = np.isfinite(xs) & (xs >= 0.0) & (xs <= w - 1)
    map_x = np.where(valid, xs, 0.0).astype(np.float32)
    map_y = np.repeat(np.arange(h, dtype=np.float32)[:, None], w, axis=1)
    src = np.ascontiguousarray(values, dtype=np.float32)
    warped = cv2.remap(src, map_x, map_y, interpolation=cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE)
    if warped.ndim == 2:
        warped = warped[..., None]
    return warped, valid


def consistent_right(ambient_left: np.ndarray, light_left: np.ndarray,
                     ambient_right: np.ndarray, light_right: np.ndarray, colour: np.ndarray,
                     level: float, disparity_right: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """The right decomposition re-split with the left's flash share (module docstring).

    ``level`` is the capture's light level (> 0). Returns (A', S_F') of the right camera,
    the same shapes and channel count as given, and diagnostics: the share of pixels carried
    over and the median absolute disagreement of the two views' flash shares there before.
    """
    if level <= 0:
        raise ValueError("a capture without onboard light has no flash share to carry over")
    colour = np.asarray(colour, np.float32)
    a_r = np.asarray(ambient_right, np.float32)
    s_r = np.asarray(light_right, np.float32)
    capture_r = a_r + flash_contribution(s_r, colour, level)          # what the split keeps
    share_l, valid = warp_left_to_right(
        flash_share(ambient_left, light_left, colour, level), disparity_right)
    share_r = flash_share(a_r, s_r, colour, level)
    share = np.where(valid[..., None], np.clip(share_l, 0.0, 1.0), share_r)
    phi = share * capture_r                                            # (H, W, 3)
    if s_r.shape[-1] == 1:   # one light channel: its luminance, capped so that A' >= 0
        y_colour = float(colour @ LUMA)
        light = (phi @ LUMA)[..., None] / (level * y_colour)
        cap = np.min(capture_r / (level * np.maximum(colour, EPS)), axis=-1, keepdims=True)
        light = np.minimum(light, cap)
    else:
        light = phi / (level * np.maximum(colour, EPS))
    ambient = np.maximum(capture_r - flash_contribution(light, colour, level), 0.0)
    disagreement = np.abs(share_l - share_r)[valid]
    stats = {"matched_fraction": float(valid.mean()),
             "share_disagreement_median": float(np.median(disagreement))
             if disagreement.size else float("nan")}
    return ambient.astype(np.float32), light.astype(np.float32), stats
