"""DNG RAW stills: written with tifffile so that LibRaw (rawpy) reads them like a camera's.

A minimal DNG is a TIFF with a CFA image (photometric 32803) plus the DNG tags LibRaw
needs to know the mosaic layout (CFARepeatPatternDim, CFAPattern), the sensor's levels
(BlackLevel, WhiteLevel) and a colour transform (ColorMatrix1, AsShotNeutral; identity
and neutral here, because the pipeline works in the sensor's own linear RGB).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError
from lightning_pipe.sensor import CFA_PATTERNS, SensorModel

# TIFF/EP CFA colour codes: 0 = red, 1 = green, 2 = blue.
_CFA_CODE = {"R": 0, "G": 1, "B": 2}
# LibRaw refuses images with a side under 22 pixels as "not RAW".
LIBRAW_MIN_SIDE = 22


def cfa_pattern_bytes(cfa: str) -> bytes:
    """CFAPattern tag value of a 2x2 pattern name, row-major, e.g. RGGB -> 00 01 01 02."""
    return bytes(_CFA_CODE[c] for c in cfa)


def write_dng(path: str | Path, mosaic: np.ndarray, sensor: SensorModel) -> None:
    """Write an (H, W) uint16 Bayer mosaic as a DNG, atomically."""
    import tifffile

    arr = np.asarray(mosaic)
    if arr.ndim != 2 or arr.shape[0] % 2 or arr.shape[1] % 2:
        raise ValueError(f"{path}: need an (H, W) mosaic with even sides, got {arr.shape}")
    if min(arr.shape) < LIBRAW_MIN_SIDE:
        raise ValueError(f"{path}: LibRaw cannot read RAW images under {LIBRAW_MIN_SIDE} pixels "
                         f"a side, got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer) or (arr.size and (
            arr.min() < 0 or arr.max() > 2**sensor.bit_depth - 1)):
        raise ValueError(f"{path}: mosaic must hold integer {sensor.bit_depth}-bit samples")
    arr = np.ascontiguousarray(arr, dtype=np.uint16)
    identity = [(1, 1), (0, 1), (0, 1), (0, 1), (1, 1), (0, 1), (0, 1), (0, 1), (1, 1)]
    extratags = [
        (50706, "B", 4, (1, 4, 0, 0), True),                       # DNGVersion
        (50707, "B", 4, (1, 1, 0, 0), True),                       # DNGBackwardVersion
        (50708, "s", 0, "lightning-pipe virtual sensor", True),    # UniqueCameraModel
        (33421, "H", 2, (2, 2), True),                             # CFARepeatPatternDim
        (33422, "B", 4, tuple(cfa_pattern_bytes(sensor.cfa)), True),  # CFAPattern
        (50710, "B", 3, (0, 1, 2), True),                          # CFAPlaneColor
        (50711, "H", 1, 1, True),                                  # CFALayout: rectangular
        (50714, "H", 1, sensor.black_level, True),                 # BlackLevel
        (50717, "H", 1, sensor.white_level, True),                 # WhiteLevel
        (50721, "2i", 9, tuple(v for pair in identity for v in pair), True),  # ColorMatrix1
        (50728, "2I", 3, (1, 1, 1, 1, 1, 1), True),                # AsShotNeutral
        (50778, "H", 1, 21, True),                                 # CalibrationIlluminant1: D65
    ]
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        tifffile.imwrite(
            fh, arr, photometric=32803, compression=None, planarconfig=None,
            subfiletype=0, bitspersample=16, metadata=None, extratags=extratags,
        )


@dataclass(frozen=True)
class RawStill:
    """A RAW still as LibRaw decoded it: visible mosaic, CFA layout and sensor levels."""

    mosaic: np.ndarray   # (H, W) uint16
    cfa: str             # "RGGB", ...
    black_level: int
    white_level: int


def read_dng(path: str | Path) -> RawStill:
    """Read a RAW file (DNG or any LibRaw format) into its mosaic and levels.

    Raises InputError when LibRaw cannot open it or it is not a 2x2 Bayer RAW.
    """
    import rawpy

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "RAW file does not exist")
    try:
        with rawpy.imread(str(path)) as raw:
            mosaic = np.array(raw.raw_image_visible, dtype=np.uint16, copy=True)
            pattern = np.array(raw.raw_pattern)
            colour_desc = raw.color_desc.decode("ascii", "replace")
            blacks = [int(b) for b in raw.black_level_per_channel]
            white = int(raw.white_level)
    except (rawpy.LibRawError, OSError, ValueError) as exc:
        raise InputError(path, f"not a readable RAW file ({type(exc).__name__}: {exc})") from exc
    if pattern is None or pattern.shape != (2, 2):
        raise InputError(path, f"not a 2x2 Bayer RAW (raw_pattern {pattern})")
    # raw_pattern indexes color_desc (e.g. "RGBG": two greens with different indices).
    cfa = "".join(colour_desc[int(i)] for i in pattern.ravel())
    if cfa not in CFA_PATTERNS:
        raise InputError(path, f"unsupported CFA layout {cfa!r}")
    if len(set(blacks)) != 1:
        raise InputError(path, f"per-channel black levels differ ({blacks}); unsupported")
    if not 0 <= blacks[0] < white:
        raise InputError(path, f"black level {blacks[0]} not below white level {white}")
    return RawStill(mosaic, cfa, blacks[0], white)
