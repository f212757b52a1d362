"""The RAW sensor model shared by the simulator (to make captures) and the scorers (to judge
relit images as the sensor would have recorded them).

Linear unit: 1.0 is the clipping point, i.e. ``white_level - black_level`` DN, which is
``full_well_e`` photo-electrons. A capture of linear radiance x is
``DN = clip(round((Poisson(x·full_well) + N(0, read_noise)) · gain) + black, 0, white)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

CFA_PATTERNS = ("RGGB", "BGGR", "GBRG", "GRBG")


@dataclass(frozen=True)
class SensorModel:
    bit_depth: int = 12
    black_level: int = 64
    white_level: int = 4095
    full_well_e: float = 4000.0
    read_noise_e: float = 4.0
    cfa: str = "RGGB"

    def __post_init__(self) -> None:
        for name in ("bit_depth", "black_level", "white_level"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"{name} must be an integer, got {value!r}")
        if not 8 <= self.bit_depth <= 16:  # DNs are uint16; more bits would wrap
            raise ValueError(f"bit_depth must be 8..16, got {self.bit_depth}")
        if self.cfa not in CFA_PATTERNS:
            raise ValueError(f"unknown CFA pattern {self.cfa}; use one of {CFA_PATTERNS}")
        if not 0 <= self.black_level < self.white_level <= 2**self.bit_depth - 1:
            raise ValueError("need 0 <= black_level < white_level <= 2**bit_depth - 1")
        if not (math.isfinite(self.full_well_e) and math.isfinite(self.read_noise_e)
                and self.full_well_e > 0 and self.read_noise_e >= 0):  # NaN fails every test
            raise ValueError("full_well_e must be finite and > 0, read_noise_e finite and >= 0")

    @property
    def dn_range(self) -> int:
        return self.white_level - self.black_level

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SensorModel:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})

    def electrons(self, linear: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Photo-electrons plus read noise; ``rng=None`` gives the noise-free expectation."""
        signal = np.clip(np.asarray(linear, dtype=np.float64), 0.0, None) * self.full_well_e
        if rng is None:
            return signal
        # Shot noise: the normal approximation, indistinguishable from Poisson above ~50 e-,
        # then exact Poisson draws only on the photosites below that (a few % in most
        # frames; drawing Poisson everywhere took 60 % of a frame's capture time).
        shot = signal + np.sqrt(signal) * rng.standard_normal(signal.shape)
        low = signal < 50.0
        shot[low] = rng.poisson(signal[low])
        return shot + self.read_noise_e * rng.standard_normal(signal.shape)

    def to_dn(self, linear: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Digital numbers (uint16) of a linear image or mosaic, clipped like the ADC."""
        dn = np.rint(self.electrons(linear, rng) * (self.dn_range / self.full_well_e))
        out: np.ndarray = np.clip(dn + self.black_level, 0, self.white_level).astype(np.uint16)
        return out

    def dn_to_linear(self, dn: np.ndarray) -> np.ndarray:
        """Black-subtract and scale so that 1.0 is the white level (float32): ingest's own
        decoder, so a simulated frame and a captured one agree to the bit."""
        from lightning_pipe.formats.demosaic import to_linear

        return to_linear(np.asarray(dn), self.black_level, self.white_level)

    def saturated(self, linear: np.ndarray) -> np.ndarray:
        """Mask of pixels at the clipping point (any channel)."""
        arr = np.asarray(linear)
        mask = np.asarray(arr >= 1.0 - 0.5 / self.dn_range)
        return np.asarray(mask.any(axis=-1)) if arr.ndim == 3 else mask


def mosaic(rgb: np.ndarray, cfa: str = "RGGB") -> np.ndarray:
    """Sample an (H, W, 3) image through a 2x2 colour filter array into an (H, W) mosaic."""
    if cfa not in CFA_PATTERNS:
        raise ValueError(f"unknown CFA pattern {cfa}")
    h, w, _ = rgb.shape
    channel = {"R": 0, "G": 1, "B": 2}
    out = np.empty((h, w), dtype=rgb.dtype)
    for i, (dy, dx) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
        out[dy::2, dx::2] = rgb[dy::2, dx::2, channel[cfa[i]]]
    return out
