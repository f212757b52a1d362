"""Decomposition tables and the relighting operator ``I^k = A + k·S_F·C_F``.

CLID writes one decomposition per frame (ambient A, light map S_F) and one light colour C_F
per model, instead of K copies of every frame; any level's image is one multiply-add away.
Every later stage (scores, SLAM feeding, policy data) reads relit images through here.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import InputError, refuse_non_finite
from lightning_pipe.store import ArraySpec, TensorTableReader, TensorTableWriter, image_size

DECOMPOSITION_KIND = "decomposition"


def relight(ambient: np.ndarray, light: np.ndarray, colour: np.ndarray,
            levels: np.ndarray | Sequence[float] | float, clip: bool = True) -> np.ndarray:
    """Relit images at ``levels``.

    ambient (..., H, W, 3), light (..., H, W, 1), colour (3,), levels scalar or (K,).
    Returns (..., H, W, 3) for a scalar level, (..., K, H, W, 3) for a vector of levels.
    ``clip`` applies the sensor's saturation at 1.0 (use it wherever the image stands in
    for a capture).
    """
    ambient = np.asarray(ambient, dtype=np.float32)
    flash = np.asarray(light, dtype=np.float32) * np.asarray(colour, dtype=np.float32)
    k = np.asarray(levels, dtype=np.float32)
    if k.ndim == 0:
        out = ambient + k * flash
    else:
        shape = (-1, 1, 1, 1)
        out = ambient[..., None, :, :, :] + k.reshape(shape) * flash[..., None, :, :, :]
    relit: np.ndarray = np.clip(out, 0.0, 1.0) if clip else out
    return relit


def decomposition_writer(path: str | Path, height: int, width: int,
                         metadata: Mapping[str, Any], stereo: bool = False,
                         rows_per_group: int = 16, light_channels: int = 1) -> TensorTableWriter:
    """Writer for a decomposition table (metadata must hold ``light_colour``).

    A stereo table also holds ``ambient_right`` and ``light_right``. ``light_channels`` = 3
    stores an RGB light map (CLID's optional variant; ``relight`` broadcasts either shape).
    """
    if len(metadata.get("light_colour", ())) != 3:
        raise ValueError("decomposition metadata needs light_colour (3 floats)")
    if light_channels not in (1, 3):
        raise ValueError("light_channels must be 1 or 3")
    light_shape = (height, width, light_channels)
    arrays = [ArraySpec("ambient", (height, width, 3)), ArraySpec("light", light_shape)]
    if stereo:
        arrays += [ArraySpec("ambient_right", (height, width, 3)),
                   ArraySpec("light_right", light_shape)]
    scalars = {"frame_index": "int32", "timestamp_ns": "int64"}
    meta = {"height": height, "width": width, "stereo": stereo, **metadata}
    return TensorTableWriter(path, DECOMPOSITION_KIND, arrays, scalars, meta, rows_per_group)


class DecompositionTable:
    """Streamed access to a sequence's decomposition and its relit images."""

    def __init__(self, path: str | Path):
        self.table = TensorTableReader(path, kind=DECOMPOSITION_KIND)
        self.path = self.table.path
        self.metadata = self.table.metadata
        self.height, self.width = image_size(self.table)
        try:
            colour = np.asarray(self.metadata.get("light_colour", []), dtype=np.float32)
        except (TypeError, ValueError):
            colour = np.zeros(0, np.float32)
        if colour.shape != (3,) or not np.all(np.isfinite(colour)):
            raise InputError(self.path, "metadata light_colour must be 3 finite numbers")
        self.light_colour = colour
        self.stereo = bool(self.metadata.get("stereo", False))
        self._check_array_shapes()
        self._check_frame_order()

    def _check_array_shapes(self) -> None:
        """Each component at the table's own size: A (H, W, 3), S (H, W, 1 or 3), both cameras
        of a stereo table. A one-channel ambient would be spread to three channels by
        ``relight`` and an array of another size relit at that size, both without a word."""
        sides = [("ambient", "light"), ("ambient_right", "light_right")] if self.stereo \
            else [("ambient", "light")]
        for ambient_name, light_name in sides:
            for name in (ambient_name, light_name):
                spec = self.table.arrays.get(name)
                if spec is None:
                    raise InputError(self.path, f"has no array column '{name}'")
                channels = (3,) if name == ambient_name else (1, 3)
                shape = tuple(spec.shape)
                if len(shape) != 3 or shape[:2] != (self.height, self.width) \
                        or shape[2] not in channels:
                    want = " or ".join(f"{(self.height, self.width, c)}" for c in channels)
                    raise InputError(self.path, f"array '{name}' has shape {shape}, the table's "
                                                f"size needs {want}")

    def _check_frame_order(self) -> None:
        """Frames in recording order, each once: every consumer pairs row t with frame t
        and consecutive rows as consecutive frames (the matching score, the schedule)."""
        if len(self) < 2:
            return
        index = self.table.column("frame_index").astype(np.int64)
        stamps = self.timestamps_ns.astype(np.int64)
        for name, values in (("frame_index", index), ("timestamp_ns", stamps)):
            bad = np.flatnonzero(np.diff(values) <= 0)
            if bad.size:
                raise InputError(self.path, f"{name} does not increase at row {int(bad[0]) + 1} "
                                            f"({int(values[bad[0]])} then "
                                            f"{int(values[bad[0] + 1])})")

    def __len__(self) -> int:
        return len(self.table)

    @property
    def timestamps_ns(self) -> np.ndarray:
        return self.table.column("timestamp_ns")

    def iter_components(self, batch_size: int = 8, start: int = 0, stop: int | None = None,
                        right: bool = False
                        ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Yield (frame_index (B,), ambient (B,H,W,3), light (B,H,W,1)) for rows start..stop."""
        if right and not self.stereo:
            raise InputError(self.path, "has no right-camera decomposition")
        names = ["ambient_right", "light_right"] if right else ["ambient", "light"]
        stop = len(self) if stop is None else min(stop, len(self))
        row = 0
        for raw in self.table.iter_batches(["frame_index", *names], batch_size):
            batch = {"frame_index": raw["frame_index"], "ambient": raw[names[0]],
                     "light": raw[names[1]]}
            n = len(batch["frame_index"])
            lo, hi = max(start - row, 0), min(stop - row, n)
            row += n
            if hi > lo:
                index = batch["frame_index"][lo:hi]
                ambient = batch["ambient"][lo:hi].astype(np.float32)
                light = batch["light"][lo:hi].astype(np.float32)
                refuse_non_finite(self.path, index, "frame",
                                  **{names[0]: ambient, names[1]: light})
                yield index, ambient, light
            if row >= stop:
                break

    def iter_relit(self, levels: Sequence[float] | np.ndarray, batch_size: int = 8, start: int = 0,
                   stop: int | None = None, right: bool = False
                   ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield (frame_index (B,), images (B, K, H, W, 3)) clipped like the sensor."""
        for idx, ambient, light in self.iter_components(batch_size, start, stop, right):
            yield idx, relight(ambient, light, self.light_colour, np.asarray(levels))

    def relit_at(self, rows: Sequence[int], levels: Sequence[float], right: bool = False
                 ) -> np.ndarray:
        """Frames ``rows[i]`` each at its own level ``levels[i]`` -> (N, H, W, 3)."""
        if len(levels) != len(rows):  # one level would silently light every row
            raise ValueError(f"relit_at: {len(rows)} rows but {len(levels)} levels")
        names = ["ambient_right", "light_right"] if right else ["ambient", "light"]
        got = self.table.take(rows, ["frame_index", *names])
        ambient, light = got[names[0]].astype(np.float32), got[names[1]].astype(np.float32)
        refuse_non_finite(self.path, got["frame_index"], "frame",
                          **{names[0]: ambient, names[1]: light})
        k = np.asarray(levels, dtype=np.float32).reshape(-1, 1, 1, 1)
        out = ambient + k * light * self.light_colour
        return np.clip(out, 0.0, 1.0)
