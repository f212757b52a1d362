"""The ROS image encodings the pipeline understands, and how their bytes are laid out.

One table serves the bag writer (to check what it is given) and ingest (to decode):
an encoding fixes the channel count, the sample type and, for Bayer data, the CFA.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Encoding:
    name: str
    channels: int          # 1 for mosaics and mono, 3 for colour
    bits: int              # 8 or 16 bits per sample
    cfa: str | None = None  # "RGGB", ... for Bayer mosaics
    channel_order: str = ""  # "RGB" / "BGR" for colour encodings

    @property
    def dtype(self) -> np.dtype:
        return np.dtype(np.uint8 if self.bits == 8 else np.uint16)

    @property
    def bytes_per_pixel(self) -> int:
        return self.channels * self.bits // 8

    def shape(self, height: int, width: int) -> tuple[int, ...]:
        return (height, width) if self.channels == 1 else (height, width, self.channels)


def _table() -> dict[str, Encoding]:
    table: dict[str, Encoding] = {}
    for cfa in ("RGGB", "BGGR", "GBRG", "GRBG"):
        for bits in (8, 16):
            name = f"bayer_{cfa.lower()}{bits}"
            table[name] = Encoding(name, 1, bits, cfa=cfa)
    table["mono8"] = Encoding("mono8", 1, 8)
    table["mono16"] = Encoding("mono16", 1, 16)
    table["rgb8"] = Encoding("rgb8", 3, 8, channel_order="RGB")
    table["bgr8"] = Encoding("bgr8", 3, 8, channel_order="BGR")
    return table


ENCODINGS: dict[str, Encoding] = _table()


def lookup(name: str) -> Encoding | None:
    """The encoding called ``name`` (ROS spelling, case-sensitive), or None if unsupported."""
    return ENCODINGS.get(name)


def bayer_encoding(cfa: str, bits: int = 16) -> str:
    """ROS name of a Bayer encoding, e.g. ("RGGB", 16) -> "bayer_rggb16"."""
    return f"bayer_{cfa.lower()}{bits}"
