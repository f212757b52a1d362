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


def test_a_flipped_byte_is_an_error_naming_the_file_never_other_pixels(tmp_path):
    """Pages carry checksums and the reader verifies them; a damaged page is an InputError
    that names the file (found by a review: single flipped bytes changed decoded images)."""
    from lightning_pipe.errors import InputError

    path = tmp_path / "t.parquet"
    rng = np.random.default_rng(0)
    images = rng.uniform(0, 1, (6, 2, 2, 3)).astype(np.float32)
    with TensorTableWriter(path, "test", [ArraySpec("image", (2, 2, 3), "float32")], SCALARS,
                           {}, 3) as writer:
        for i, image in enumerate(images):
            writer.append(frame_index=i, timestamp_ns=i, image=image)
    data = path.read_bytes()
    changed = 0
    for offset in range(4, len(data) // 2, 3):   # the row groups' pages, not the footer
        damaged = tmp_path / "d.parquet"
        damaged.write_bytes(data[:offset] + bytes([data[offset] ^ 0xFF]) + data[offset + 1:])
        try:
            table = TensorTableReader(damaged, kind="test")
            got = np.concatenate([b["image"] for b in table.iter_batches(["image"], 6)])
            scalars = table.column("frame_index")
        except InputError as exc:
            assert str(damaged) in str(exc)
            continue
        changed += int(not (np.array_equal(got, images) and np.array_equal(scalars, range(6))))
    assert changed == 0
