"""Linear frame tables: the output of ingest and the input of every later stage.

A frame table (kind ``frames``) holds one row per posed frame of one recording:
``frame_index`` (int32, 0..T-1 after dropping unposed frames), ``timestamp_ns`` (int64),
``level`` (float32, commanded light level in [0, 1]), the ground-truth camera-to-world pose
``tx ty tz qx qy qz qw`` (float64, TUM order) and ``image`` — demosaiced linear RGB, black
level subtracted and divided by (white - black), so 1.0 is the clipping point — as a float16
(H, W, 3) array. A stereo rig adds ``image_right``. Metadata: see ``docs/formats.md``.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import InputError, refuse_non_finite
from lightning_pipe.store import ArraySpec, TensorTableReader, TensorTableWriter, image_size

FRAMES_KIND = "frames"
POSE_COLUMNS = ("tx", "ty", "tz", "qx", "qy", "qz", "qw")
SCALARS = {"frame_index": "int32", "timestamp_ns": "int64", "level": "float32",
           **{c: "float64" for c in POSE_COLUMNS}}


def frame_writer(path: str | Path, height: int, width: int, metadata: Mapping[str, Any],
                 stereo: bool = False, rows_per_group: int = 16) -> TensorTableWriter:
    """A writer for a frame table; use as a context manager and ``append`` per frame."""
    arrays = [ArraySpec("image", (height, width, 3))]
    if stereo:
        arrays.append(ArraySpec("image_right", (height, width, 3)))
    meta = {"height": height, "width": width, "stereo": stereo, **metadata}
    return TensorTableWriter(path, FRAMES_KIND, arrays, SCALARS, meta, rows_per_group)


class FrameTable:
    """Read access to a frame table: scalars at once, images streamed."""

    def __init__(self, path: str | Path):
        self.table = TensorTableReader(path, kind=FRAMES_KIND)
        self.path = self.table.path
        self.metadata = self.table.metadata
        self.height, self.width = image_size(self.table)
        self.stereo = bool(self.metadata.get("stereo", False))
        for name in ("image", "image_right") if self.stereo else ("image",):
            spec = self.table.arrays.get(name)
            if spec is None or tuple(spec.shape) != (self.height, self.width, 3):
                got = "no such column" if spec is None else f"shape {tuple(spec.shape)}"
                raise InputError(self.path, f"array '{name}': {got}; frames are linear RGB "
                                            f"at the table's size, {(self.height, self.width, 3)}")

    def __len__(self) -> int:
        return len(self.table)

    @property
    def timestamps_ns(self) -> np.ndarray:
        return self.table.column("timestamp_ns")

    @property
    def levels(self) -> np.ndarray:
        return self.table.column("level")

    @property
    def poses(self) -> np.ndarray:
        """(T, 7) ground-truth poses, TUM order tx ty tz qx qy qz qw."""
        return np.stack([self.table.column(c) for c in POSE_COLUMNS], axis=1)

    @property
    def intrinsics(self) -> dict[str, float]:
        return dict(self.metadata["intrinsics"])

    def iter_images(self, batch_size: int = 16, right: bool = False
                    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield (frame_index (B,), images (B, H, W, 3) float32) in order."""
        name = "image_right" if right else "image"
        if right and not self.stereo:
            raise InputError(self.path, "has no right-camera images (not a stereo recording)")
        for batch in self.table.iter_batches(["frame_index", name], batch_size):
            images = batch[name].astype(np.float32)
            refuse_non_finite(self.path, batch["frame_index"], "frame", **{name: images})
            yield batch["frame_index"], images

    def images(self, rows: list[int], right: bool = False) -> np.ndarray:
        name = "image_right" if right else "image"
        got = self.table.take(rows, ["frame_index", name])
        images = got[name].astype(np.float32)
        refuse_non_finite(self.path, got["frame_index"], "frame", **{name: images})
        return images
