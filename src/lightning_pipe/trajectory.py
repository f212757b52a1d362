"""TUM trajectory files (``t tx ty tz qx qy qz qw``), the exchange format for evo and SLAM."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError


def write_tum(path: str | Path, timestamps_s: np.ndarray, poses: np.ndarray) -> None:
    """Write (N,) seconds and (N, 7) poses (tx ty tz qx qy qz qw) atomically."""
    timestamps_s = np.asarray(timestamps_s, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 7 or len(poses) != len(timestamps_s):
        raise ValueError(f"{path}: need (N,) timestamps and (N, 7) poses, got "
                         f"{timestamps_s.shape} and {poses.shape}")
    with atomic_path(path) as tmp:
        np.savetxt(tmp, np.column_stack([timestamps_s, poses]), fmt="%.9f")


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM file; returns (N,) seconds and (N, 7) poses. Empty files give N = 0."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "trajectory file does not exist")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 8:
            raise InputError(path, f"line {number}: expected 8 numbers (t x y z qx qy qz qw), "
                                   f"found {len(parts)}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError as exc:
            raise InputError(path, f"line {number}: not a number ({exc})") from exc
    data = np.asarray(rows, dtype=np.float64).reshape(-1, 8)
    if not np.all(np.isfinite(data)):
        raise InputError(path, "trajectory holds NaN or infinite values")
    return data[:, 0], data[:, 1:]
