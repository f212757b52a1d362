"""TUM trajectory files (``t tx ty tz qx qy qz qw``), the exchange format for evo and SLAM."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError, read_text_input

log = logging.getLogger(__name__)

# How far from 1 a pose quaternion's norm may be (the recordings' pose reader's tolerance).
QUATERNION_TOLERANCE = 1e-2


def write_tum(path: str | Path, timestamps_s: np.ndarray, poses: np.ndarray) -> None:
    """Write (N,) seconds and (N, 7) poses (tx ty tz qx qy qz qw) atomically."""
    timestamps_s = np.asarray(timestamps_s, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 7 or len(poses) != len(timestamps_s):
        raise ValueError(f"{path}: need (N,) timestamps and (N, 7) poses, got "
                         f"{timestamps_s.shape} and {poses.shape}")
    with atomic_path(path) as tmp:
        np.savetxt(tmp, np.column_stack([timestamps_s, poses]), fmt="%.9f")


def read_tum(path: str | Path, ordered: bool = False,
             what: str = "trajectory") -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM file; returns (N,) seconds and (N, 7) poses. Empty files give N = 0.

    ``ordered``: the stamps must increase. A stamp equal to the one before is a duplicate
    (real recordings have them: TUM fr2/desk's ground truth holds one, and evo accepts it):
    the first pose is kept and one warning names the dropped lines and their count. A stamp
    below the one before is an error naming its line.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"{what} file does not exist")
    text = read_text_input(path)
    rows = []
    lines = []
    for number, line in enumerate(text.splitlines(), start=1):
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
        lines.append(number)
    data = np.asarray(rows, dtype=np.float64).reshape(-1, 8)
    if not np.all(np.isfinite(data)):
        bad = lines[int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])]
        raise InputError(path, f"line {bad}: NaN or infinite value")
    # As the recordings' pose reader (ingest.sequence): qx qy qz qw must be a unit quaternion
    # (to 1e-2; a zero one is no rotation at all). The values are kept as they are.
    norms = np.linalg.norm(data[:, 4:], axis=1)
    off = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_TOLERANCE)
    if off.size:
        i = int(off[0])
        raise InputError(path, f"line {lines[i]}: quaternion (qx qy qz qw) has norm "
                               f"{norms[i]:.6g}, not unit length")
    if ordered and len(data) > 1:
        data = _drop_duplicate_stamps(path, data, lines, what)
    return data[:, 0], data[:, 1:]


def _drop_duplicate_stamps(path: Path, data: np.ndarray, lines: list[int],
                           what: str) -> np.ndarray:
    t = data[:, 0]
    step = np.diff(t)
    back = np.flatnonzero(step < 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(path, f"line {lines[i]}: {what} timestamp {t[i]:.9f} is before "
                               f"{t[i - 1]:.9f} on line {lines[i - 1]} (stamps must increase)")
    duplicate = np.concatenate([[False], step == 0])
    if duplicate.any():
        dropped = [lines[i] for i in np.flatnonzero(duplicate)]
        shown = ", ".join(str(n) for n in dropped[:10]) + (" ..." if len(dropped) > 10 else "")
        log.warning("%s: %d duplicate %s timestamp(s) on line(s) %s; kept the first pose of "
                    "each", path, len(dropped), what, shown)
        data = data[~duplicate]
    return data
