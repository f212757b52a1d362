# SPDX-License-Identifier: GPL-3.0-or-later
"""The 8-bit frames of one condition, rendered once and shared by all its SLAM repeats.

Why: a SLAM run of a relit condition first records every frame at its scheduled level
through the one capture model, for both cameras. That draw is seeded by (seed, frame, level,
camera) and not by the repeat, so every repeat of a condition sees bit-identical images;
only ORB-SLAM3's threads differ between repeats. Rendering took more than half of a relit
stereo run (about 2.3 s per camera for 230 frames against about 3.3 s of tracking), so the
pipeline renders each condition once (``slam-render``) and its repeats read the result
(``slam-run --rendered``), and a tuning trial renders each schedule once for its repeats.

A rendered directory holds ``left.npy`` (and ``right.npy`` for stereo), (T, H, W) uint8,
and ``render.json``: what it was rendered from. A run refuses a directory rendered from
anything else (another table, schedule, frame count, size, camera set or noise seed).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError
from lightning_pipe.slam.process import clean_stale_temporaries
from lightning_pipe.slam.sources import FrameSource

RECORD = "render.json"


@dataclass(frozen=True)
class RenderedFrames:
    """Paths of a condition's rendered cameras (``right`` is None for a monocular run)."""

    left: Path
    right: Path | None


def _sha1(values: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(values).tobytes()).hexdigest()


def render_record(source: FrameSource, stereo: bool, noise_seed: int | None) -> dict[str, Any]:
    """What the frames of ``source`` depend on; two sources with equal records render alike.

    The per-frame levels and frame indices stand for the schedule; the table is named by its
    file name and size (a different recording of the same path differs in size).
    """
    return {"kind": source.kind, "table": source.path.name,
            "table_bytes": source.path.stat().st_size, "frames": len(source),
            "height": source.height, "width": source.width, "stereo": bool(stereo),
            "noise_seed": noise_seed, "frame_index_sha1": _sha1(source.frame_index.astype(np.int64)),
            "levels_sha1": _sha1(source.levels.astype(np.float64))}


def render_cameras(source: FrameSource, directory: Path, stereo: bool,
                   noise_seed: int | None) -> RenderedFrames:
    """Write ``left.npy`` (and ``right.npy``) of ``source`` into an existing ``directory``."""
    left = source.render_gray8(directory / "left.npy", noise_seed=noise_seed)
    right = source.render_gray8(directory / "right.npy", right=True, noise_seed=noise_seed) \
        if stereo else None
    return RenderedFrames(left, right)


def render_frames(source: FrameSource, out_dir: str | Path, stereo: bool,
                  noise_seed: int | None) -> RenderedFrames:
    """Render both cameras (or the left one) of ``source`` into ``out_dir``, atomically."""
    out_dir = Path(out_dir)
    clean_stale_temporaries(out_dir)  # full-size frames a killed render left beside it
    with atomic_path(out_dir, record=RECORD) as tmp:
        tmp.mkdir(parents=True)
        render_cameras(source, tmp, stereo, noise_seed)
        record = render_record(source, stereo, noise_seed)
        (tmp / RECORD).write_text(json.dumps(record, indent=2) + "\n")
    return RenderedFrames(out_dir / "left.npy", out_dir / "right.npy" if stereo else None)


def open_rendered(path: str | Path, source: FrameSource, stereo: bool,
                  noise_seed: int | None) -> RenderedFrames:
    """The rendered frames in ``path``, checked against what this run would render itself."""
    path = Path(path)
    record_path = path / RECORD
    if not record_path.is_file():
        raise InputError(path, f"is not a rendered-frames directory (no {RECORD})")
    try:
        record = json.loads(record_path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(record_path, f"corrupt record ({exc})") from exc
    expected = render_record(source, stereo, noise_seed)
    differing = sorted(k for k in expected if record.get(k) != expected[k])
    if differing:
        raise InputError(path, "was rendered from other input than this run's "
                               f"({', '.join(differing)} differ)")
    shape = (len(source), source.height, source.width)
    cameras = [("left", path / "left.npy")] + ([("right", path / "right.npy")] if stereo else [])
    for name, file in cameras:
        try:
            frames = np.load(file, mmap_mode="r")
        except (OSError, ValueError) as exc:
            raise InputError(file, f"unreadable {name} frames ({exc})") from exc
        if frames.dtype != np.uint8 or frames.shape != shape:
            raise InputError(file, f"holds {frames.dtype} {frames.shape}, expected uint8 {shape}")
    return RenderedFrames(path / "left.npy", path / "right.npy" if stereo else None)
