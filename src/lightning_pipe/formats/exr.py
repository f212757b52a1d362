"""OpenEXR images (linear float RGB): simulator ground truth and the MIT dataset.

Uses the OpenEXR v3 Python API. Files store float32 channels R, G, B; reading also
accepts an "RGB" layer or half-float channels, and refuses NaN/inf and other channel sets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError


def write_exr(path: str | Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) float image as float32 R, G, B channels (ZIP), atomically."""
    import OpenEXR

    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or 0 in arr.shape:
        raise ValueError(f"{path}: need an (H, W, 3) image, got {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{path}: image holds NaN or infinite values")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    channels = {name: np.ascontiguousarray(arr[..., i]) for i, name in enumerate("RGB")}
    with atomic_path(path) as tmp:
        OpenEXR.File(header, channels).write(str(tmp))


def read_exr(path: str | Path) -> np.ndarray:
    """Read an RGB EXR as (H, W, 3) float32; InputError when unreadable, not RGB or not finite."""
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "EXR file does not exist")
    try:
        if not OpenEXR.isOpenExrFile(str(path)):
            raise InputError(path, "not an OpenEXR file")
        with OpenEXR.File(str(path), separate_channels=True) as exr:
            channels = {name: np.asarray(ch.pixels) for name, ch in exr.channels().items()}
    except InputError:
        raise
    except Exception as exc:  # the binding raises bare RuntimeError/Exception on corrupt data
        raise InputError(path, f"unreadable EXR ({type(exc).__name__}: {exc})") from exc
    names = sorted(channels)
    wanted = [("R", "G", "B"), ("RGB.R", "RGB.G", "RGB.B")]
    for triple in wanted:
        if set(triple) <= set(names):
            extra = set(names) - set(triple) - {"A", "RGB.A"}
            if extra:
                raise InputError(path, f"unexpected channels {sorted(extra)} besides "
                                       f"{list(triple)}")
            planes = [channels[n] for n in triple]
            break
    else:
        raise InputError(path, f"channels {names}; need R, G, B (or an RGB layer)")
    if any(p.ndim != 2 or p.shape != planes[0].shape for p in planes):
        raise InputError(path, "R, G, B channels differ in size (subsampled?)")
    image = np.stack([p.astype(np.float32) for p in planes], axis=-1)
    if not np.all(np.isfinite(image)):
        bad = int((~np.isfinite(image)).any(axis=-1).sum())
        raise InputError(path, f"{bad} pixels hold NaN or infinite values")
    return image
