# SPDX-License-Identifier: GPL-3.0-or-later
"""A tensor table appears whole or not at all: a failure while its last row group or its
footer is written leaves nothing at the path (found by a review: the half-written temporary
was moved into place, and reading it failed on the missing footer)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from lightning_pipe.store import ArraySpec, TensorTableReader, TensorTableWriter

SCALARS = {"frame_index": "int32", "timestamp_ns": "int64"}
ARRAYS = [ArraySpec("image", (2, 2, 3))]


def _write(path, rows, rows_per_group=4):
    with TensorTableWriter(path, "test", ARRAYS, SCALARS, {}, rows_per_group) as writer:
        for i, stamp in enumerate(rows):
            writer.append(frame_index=i, timestamp_ns=stamp, image=np.zeros((2, 2, 3)))


def test_a_whole_table_is_written(tmp_path):
    _write(tmp_path / "ok.parquet", range(5))
    assert len(TensorTableReader(tmp_path / "ok.parquet", kind="test")) == 5


def test_a_failing_last_row_group_leaves_no_table(tmp_path):
    path = tmp_path / "t.parquet"
    with pytest.raises((pa.ArrowException, TypeError, ValueError)):
        _write(path, [1, 2, 3, 4, "not a stamp"])   # the 5th row is flushed at the close
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []           # no temporary left either
