"""Albedo textures: bundled photographs and seeded procedural patterns, mip-mapped.

Photographs come from the image files that ship inside scikit-image's package directory
(no downloads), so posters, boards and floors carry natural-image feature statistics.
Procedural textures (painted plaster, tiles with grout, wood grain, concrete, carpet,
brushed metal, ceiling panels) are periodic by construction (made in the Fourier domain
or on integer grids), so tiling them with world-scale UVs leaves no seams.

Every texture is linear RGB in [0, 1] and is mip-mapped: sampling picks the level whose
texel matches the pixel footprint and blends two levels (trilinear), so distant floors do
not alias into flickering noise that no real camera would record.
"""

from __future__ import annotations

import functools
import os
import zlib
from collections.abc import Callable

import numpy as np

# Bundled scikit-image files usable as textures (all in the installed package dir).
PHOTOS = {
    "brick": "brick.png", "gravel": "gravel.png", "grass": "grass.png",
    "camera": "camera.png", "coffee": "coffee.png", "astronaut": "astronaut.png",
    "chelsea": "chelsea.png", "coins": "coins.png", "text": "text.png", "page": "page.png",
    "moon": "moon.png", "rocket": "rocket.jpg", "hubble": "hubble_deep_field.jpg",
    "motorcycle": "motorcycle_left.png", "chessboard": "chessboard_GRAY.png",
    "color": "color.png", "clock": "clock_motion.png", "ihc": "ihc.png",
}
MAX_SIDE = 512          # photographs are resampled to power-of-two sides, at most this
PROCEDURAL_SIDE = 256   # side of a procedural texture's finest level


def srgb_to_linear(srgb8: np.ndarray) -> np.ndarray:
    """Decode 8-bit sRGB to linear [0, 1] (photographs are gamma-encoded)."""
    c = np.asarray(srgb8, dtype=np.float32) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def _skimage_data_dir() -> str:
    import skimage.data

    return os.path.dirname(skimage.data.__file__)


def load_photo(name: str) -> np.ndarray:
    """A bundled photograph as linear RGB float32 (H, W, 3), at most MAX_SIDE on a side."""
    import skimage.io

    if name not in PHOTOS:
        raise KeyError(f"unknown photo texture {name!r}; known: {sorted(PHOTOS)}")
    path = os.path.join(_skimage_data_dir(), PHOTOS[name])
    img = np.asarray(skimage.io.imread(path))
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    return to_power_of_two(srgb_to_linear(img[..., :3]))


def to_power_of_two(img: np.ndarray) -> np.ndarray:
    """Resample to the nearest power-of-two sides (at most MAX_SIDE), so that wrapping is a
    bit mask and every mip level halves exactly. Posters are stretched onto their quads
    anyway, so the small change of aspect ratio is immaterial."""
    import skimage.transform

    sides = [min(MAX_SIDE, 2 ** max(3, round(np.log2(s)))) for s in img.shape[:2]]
    if tuple(sides) == img.shape[:2]:
        return img.astype(np.float32)
    out = skimage.transform.resize(img, sides, order=1, anti_aliasing=True, mode="wrap")
    return out.astype(np.float32)


def _downsample(img: np.ndarray) -> np.ndarray:
    """2x2 box filter (odd trailing rows/columns dropped)."""
    h, w = img.shape[0] // 2 * 2, img.shape[1] // 2 * 2
    img = img[:h, :w]
    return 0.25 * (img[0::2, 0::2] + img[1::2, 0::2] + img[0::2, 1::2] + img[1::2, 1::2])


def _rng(key: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(key.encode()))


def periodic_noise(side: int, rng: np.random.Generator, beta: float,
                   stretch: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Tileable 1/f^beta noise, zero mean, unit std; ``stretch`` elongates it (brushed metal)."""
    white = rng.standard_normal((side, side))
    fy = np.fft.fftfreq(side)[:, None] * stretch[0]
    fx = np.fft.fftfreq(side)[None, :] * stretch[1]
    f = np.sqrt(fx**2 + fy**2)
    f[0, 0] = np.inf
    field = np.real(np.fft.ifft2(np.fft.fft2(white) / f**beta))
    field -= field.mean()
    return (field / (field.std() + 1e-12)).astype(np.float32)


def _grey(x: np.ndarray) -> np.ndarray:
    return np.repeat(np.clip(x, 0.0, 1.0)[..., None], 3, axis=2).astype(np.float32)


def _paint(rng: np.random.Generator, n: int) -> np.ndarray:
    # Painted plaster: nearly flat, faint blotches and fine grain (low feature content).
    return _grey(0.9 + 0.025 * periodic_noise(n, rng, 1.8) + 0.012 * periodic_noise(n, rng, 0.3))


def _tiles(rng: np.random.Generator, n: int, per_side: int = 4, grout: float = 0.06) -> np.ndarray:
    cell = n // per_side
    jitter = 1.0 + 0.08 * rng.standard_normal((per_side, per_side))
    y, x = np.mgrid[0:n, 0:n]
    tone = jitter[y // cell, x // cell]
    fy, fx = (y % cell) / cell, (x % cell) / cell
    in_grout = (np.minimum(fy, 1 - fy) < grout / 2) | (np.minimum(fx, 1 - fx) < grout / 2)
    base = np.where(in_grout, 0.35, 0.85 * tone) + 0.02 * periodic_noise(n, rng, 1.0)
    return _grey(base)


def _wood(rng: np.random.Generator, n: int) -> np.ndarray:
    # Grain: rings along v, distorted by low-frequency noise, plus fine fibres along u.
    y = np.arange(n)[:, None] / n
    warp = 0.08 * periodic_noise(n, rng, 2.0, stretch=(1.0, 4.0))
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (12 * (y + warp)))
    fibres = periodic_noise(n, rng, 1.0, stretch=(1.0, 12.0))
    base = 0.55 + 0.25 * rings + 0.06 * fibres
    rgb = np.stack([base, 0.72 * base, 0.45 * base], axis=-1)
    return np.clip(rgb, 0.0, 1.0).astype(np.float32)


def _concrete(rng: np.random.Generator, n: int) -> np.ndarray:
    speckle = (rng.random((n, n)) < 0.01) * -0.25
    return _grey(0.55 + 0.08 * periodic_noise(n, rng, 1.5) + 0.05 * periodic_noise(n, rng, 0.5)
                 + speckle)


def _carpet(rng: np.random.Generator, n: int) -> np.ndarray:
    base = 0.45 + 0.12 * periodic_noise(n, rng, 0.2) + 0.06 * periodic_noise(n, rng, 2.2)
    rgb = np.stack([0.7 * base, 0.8 * base, base], axis=-1)
    return np.clip(rgb, 0.0, 1.0).astype(np.float32)


def _brushed(rng: np.random.Generator, n: int) -> np.ndarray:
    # Brushed metal: long horizontal streaks, low contrast.
    return _grey(0.6 + 0.12 * periodic_noise(n, rng, 1.0, stretch=(1.0, 40.0))
                 + 0.03 * periodic_noise(n, rng, 1.5))


def _ceiling(rng: np.random.Generator, n: int) -> np.ndarray:
    # Suspended-ceiling panels: light grid, perforation speckle.
    tiles = _tiles(rng, n, per_side=2, grout=0.03)[..., 0]
    dots = (rng.random((n, n)) < 0.04) * -0.2
    return _grey(np.where(tiles < 0.5, 0.55, 0.88) + dots)


PROCEDURAL: dict[str, Callable[[np.random.Generator, int], np.ndarray]] = {
    "paint": _paint, "tiles": _tiles, "wood": _wood, "concrete": _concrete,
    "carpet": _carpet, "brushed": _brushed, "ceiling": _ceiling,
}
TEXTURE_NAMES = tuple(sorted(PHOTOS)) + tuple(sorted(PROCEDURAL))


class Texture:
    """A mip-mapped RGB texture sampled with wrap-around (repeating) coordinates."""

    def __init__(self, image: np.ndarray):
        img = np.ascontiguousarray(image, dtype=np.float32)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"texture must be (H, W, 3), got {img.shape}")
        if any(side & (side - 1) or side < 8 for side in img.shape[:2]):
            raise ValueError(f"texture sides must be powers of two >= 8, got {img.shape[:2]}")
        self.levels = [img]
        while min(self.levels[-1].shape[:2]) >= 8:  # coarsest level: 4 texels on a side
            self.levels.append(_downsample(self.levels[-1]))
        self._flat = [lv.reshape(-1, 3) for lv in self.levels]
        self.height, self.width = img.shape[:2]

    def _bilinear(self, level: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        h, w = self.levels[level].shape[:2]
        x = u * np.float32(w) - np.float32(0.5)
        y = v * np.float32(h) - np.float32(0.5)
        x0 = np.floor(x)
        y0 = np.floor(y)
        ax = (x - x0)[:, None]
        ay = (y - y0)[:, None]
        xi0 = x0.astype(np.int32) & (w - 1)   # power-of-two sides: wrap with a mask
        yi0 = y0.astype(np.int32) & (h - 1)
        xi1 = xi0 + 1
        xi1[xi1 == w] = 0
        yi1 = yi0 + 1
        yi1[yi1 == h] = 0
        row0 = yi0 * w
        row1 = yi1 * w
        flat = self._flat[level]
        top = np.take(flat, row0 + xi0, axis=0)
        top += (np.take(flat, row0 + xi1, axis=0) - top) * ax
        bottom = np.take(flat, row1 + xi0, axis=0)
        bottom += (np.take(flat, row1 + xi1, axis=0) - bottom) * ax
        top += (bottom - top) * ay
        return top

    def sample(self, u: np.ndarray, v: np.ndarray, lod: np.ndarray) -> np.ndarray:
        """RGB at repeat coordinates (u, v) (1.0 = one texture width), level of detail ``lod``
        (log2 of texels per pixel; trilinear between the two nearest levels)."""
        u = np.asarray(u, dtype=np.float32)
        v = np.asarray(v, dtype=np.float32)
        top = len(self.levels) - 1
        lod = np.clip(np.asarray(lod, dtype=np.float32), 0.0, float(top))
        if top == 0:
            return self._bilinear(0, u, v)
        base = np.minimum(lod.astype(np.int32), top - 1)
        frac = (lod - base)[:, None]
        out = np.empty((len(u), 3), dtype=np.float32)
        counts = np.bincount(base, minlength=top)
        for level in np.flatnonzero(counts):
            if counts[level] == len(u):  # one level for all: skip the gathers
                lo = self._bilinear(int(level), u, v)
                lo += (self._bilinear(int(level) + 1, u, v) - lo) * frac
                return lo
            sel = np.flatnonzero(base == level)
            lo = self._bilinear(int(level), u[sel], v[sel])
            lo += (self._bilinear(int(level) + 1, u[sel], v[sel]) - lo) * frac[sel]
            out[sel] = lo
        return out


@functools.lru_cache(maxsize=64)
def get_texture(name: str) -> Texture:
    """The texture ``name`` (a photo from PHOTOS or a procedural pattern), built once."""
    if name in PHOTOS:
        return Texture(load_photo(name))
    if name in PROCEDURAL:
        return Texture(PROCEDURAL[name](_rng(f"texture/{name}"), PROCEDURAL_SIDE))
    raise KeyError(f"unknown texture {name!r}; known: {list(TEXTURE_NAMES)}")
