"""The one way an image becomes policy input: checked, resized by area averaging, clipped.

Training tuples, offline replay, the online loop and the deployed Controller all call
:func:`policy_input`, so the network sees exactly the same kind of pixels everywhere.
"""

from __future__ import annotations

import numpy as np


class ImageProblem(ValueError):
    """An image the policy cannot use (shape, channels, NaN); callers add the source."""


def check_image(image: np.ndarray) -> np.ndarray:
    """A linear RGB (H, W, 3) float image with finite values, or ImageProblem."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        got = arr.shape[-1] if arr.ndim == 3 else f"{arr.ndim}-D"
        raise ImageProblem(f"expected a linear RGB image (H, W, 3), got shape {arr.shape} "
                           f"({got} channels)" if arr.ndim == 3 else
                           f"expected a linear RGB image (H, W, 3), got shape {arr.shape}")
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise ImageProblem(f"image of shape {arr.shape} is too small")
    if not np.issubdtype(arr.dtype, np.floating):
        raise ImageProblem(f"expected linear float values (1.0 = clipping), got {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise ImageProblem("image holds NaN or infinite values")
    return arr


def policy_input(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W, 3) linear RGB at any size -> (height, width, 3) float32 in [0, 1].

    Area averaging is what a lower-resolution sensor would have integrated, so a
    downsampled capture is still a capture (noise averages, highlights stay clipped).
    """
    import cv2

    arr = check_image(image).astype(np.float32, copy=False)
    if arr.shape[:2] != (height, width):
        arr = cv2.resize(arr, (width, height), interpolation=cv2.INTER_AREA)
    return np.clip(arr, 0.0, 1.0)
