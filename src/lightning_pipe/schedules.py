"""Light schedules: one level per frame of a sequence, and the simple schedules to compare with.

A schedule file (``results/schedules/{seq}/{sched}.parquet``, ``docs/formats.md``) holds
``frame_index``, ``timestamp_ns``, ``level``, ``level_index`` and optional per-frame float
columns (the oracle's energy terms); metadata ``lightning_pipe`` JSON has ``kind =
schedule``, ``name``, ``levels`` (the candidate set the indices refer to), ``parameters``.

The file format is the ground floor every stage shares (the oracle and the policy write
schedules, SLAM and the evaluation read them); the baselines that make schedules live in
:mod:`lightning_pipe.oracle.baselines`, the level names in :mod:`lightning_pipe.levels`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import InputError
from lightning_pipe.store import TensorTableReader, TensorTableWriter

SCHEDULE_KIND = "schedule"
REQUIRED_COLUMNS = ("frame_index", "timestamp_ns", "level", "level_index")


@dataclass
class Schedule:
    """A level index per frame; ``levels`` is the candidate set the indices refer to."""

    name: str
    frame_index: np.ndarray
    timestamp_ns: np.ndarray
    level_index: np.ndarray
    levels: np.ndarray
    terms: dict[str, np.ndarray] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.frame_index = np.asarray(self.frame_index, np.int32)
        self.timestamp_ns = np.asarray(self.timestamp_ns, np.int64)
        self.level_index = np.asarray(self.level_index, np.int32)
        self.levels = np.asarray(self.levels, np.float32)
        n = len(self.frame_index)
        if len(self.timestamp_ns) != n or len(self.level_index) != n:
            raise ValueError(f"schedule {self.name}: columns of different lengths")
        if n > 1 and not np.all(np.diff(self.frame_index) > 0):  # read_schedule refuses it
            raise ValueError(f"schedule {self.name}: frame_index is not strictly increasing")
        if n and (self.level_index.min() < 0 or self.level_index.max() >= len(self.levels)):
            raise ValueError(f"schedule {self.name}: level indices outside 0..{len(self.levels) - 1}")
        for key, values in self.terms.items():
            if len(values) != n:
                raise ValueError(f"schedule {self.name}: term {key} has {len(values)} rows, not {n}")

    def __len__(self) -> int:
        return len(self.frame_index)

    @property
    def level(self) -> np.ndarray:
        level: np.ndarray = self.levels[self.level_index]
        return level

    @property
    def metadata(self) -> dict[str, Any]:
        """The file's ``lightning_pipe`` metadata (as other stages' readers expose it)."""
        return {"kind": SCHEDULE_KIND, "name": self.name,
                "levels": [float(v) for v in self.levels], "parameters": self.parameters}


def write_schedule(path: str | Path, schedule: Schedule) -> Path:
    """Write atomically (plain Parquet columns + ``lightning_pipe`` metadata)."""
    scalars = {"frame_index": "int32", "timestamp_ns": "int64", "level": "float32",
               "level_index": "int32", **{k: "float64" for k in schedule.terms}}
    meta = {"name": schedule.name, "levels": [float(v) for v in schedule.levels],
            "parameters": schedule.parameters}
    level = schedule.level
    with TensorTableWriter(path, SCHEDULE_KIND, [], scalars, meta,
                           rows_per_group=max(1, min(len(schedule), 65536))) as writer:
        for i in range(len(schedule)):
            writer.append(frame_index=int(schedule.frame_index[i]),
                          timestamp_ns=int(schedule.timestamp_ns[i]), level=float(level[i]),
                          level_index=int(schedule.level_index[i]),
                          **{k: float(v[i]) for k, v in schedule.terms.items()})
    return Path(path)


def read_schedule(path: str | Path, levels: Sequence[float] | np.ndarray | None = None
                  ) -> Schedule:
    """Read and check a schedule; with ``levels``, also that it refers to that candidate set."""
    import pyarrow.parquet as pq

    reader = TensorTableReader(path, kind=SCHEDULE_KIND)
    names = pq.read_schema(reader.path).names
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise InputError(reader.path, f"schedule lacks columns {missing}")
    meta = reader.metadata
    cols = {c: reader.column(c) for c in REQUIRED_COLUMNS}
    if len(cols["frame_index"]) == 0:
        raise InputError(reader.path, "schedule is empty")
    stored = meta.get("levels")
    if levels is None and stored is None:
        raise InputError(reader.path, "metadata has no 'levels' and none were given")
    lv = np.asarray(levels if levels is not None else stored, np.float32)
    if levels is not None and stored is not None and (
            len(stored) != len(lv) or not np.allclose(stored, lv, atol=1e-6)):
        raise InputError(reader.path, f"schedule refers to levels {stored}, expected {lv.tolist()}")
    idx = cols["level_index"].astype(np.int64)
    level = cols["level"].astype(np.float32)
    if not np.all(np.isfinite(level)):
        raise InputError(reader.path, "level holds NaN or infinite values")
    bad = (idx < 0) | (idx >= len(lv))
    if bad.any():
        raise InputError(reader.path, f"level_index {int(idx[bad][0])} is outside 0..{len(lv) - 1}")
    off = np.abs(lv[idx] - level) > 1e-4
    if off.any():
        i = int(np.argmax(off))
        raise InputError(reader.path, f"row {i}: level {level[i]} is not level #{idx[i]} = {lv[idx[i]]}")
    frames = cols["frame_index"]
    if np.any(np.diff(frames.astype(np.int64)) <= 0):
        raise InputError(reader.path, "frame_index is not strictly increasing")
    terms = {c: reader.column(c).astype(np.float64) for c in names if c not in REQUIRED_COLUMNS}
    return Schedule(str(meta.get("name", Path(path).stem)), frames, cols["timestamp_ns"], idx, lv,
                    terms, dict(meta.get("parameters") or {}))
