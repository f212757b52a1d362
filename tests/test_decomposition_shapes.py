# SPDX-License-Identifier: GPL-3.0-or-later
"""A decomposition table whose arrays do not fit its own size is refused when it is opened
(found by a review: a one-channel ambient was spread to three channels by ``relight``, and
arrays of another size were relit at that size, both without a word)."""

from __future__ import annotations

import numpy as np
import pytest

from lightning_pipe.errors import InputError
from lightning_pipe.relight import DECOMPOSITION_KIND, DecompositionTable, decomposition_writer
from lightning_pipe.store import ArraySpec, TensorTableWriter

H, W = 8, 8
META = {"light_colour": [1.0, 1.0, 1.0]}


def _table(path, ambient_shape, light_shape, height=H, width=W):
    arrays = [ArraySpec("ambient", ambient_shape), ArraySpec("light", light_shape)]
    scalars = {"frame_index": "int32", "timestamp_ns": "int64"}
    meta = {"height": height, "width": width, "stereo": False, **META}
    with TensorTableWriter(path, DECOMPOSITION_KIND, arrays, scalars, meta, 16) as writer:
        writer.append(frame_index=0, timestamp_ns=1, ambient=np.zeros(ambient_shape, np.float32),
                      light=np.zeros(light_shape, np.float32))
    return path


def test_the_writers_own_tables_open(tmp_path):
    for channels in (1, 3):
        path = tmp_path / f"ok{channels}.parquet"
        with decomposition_writer(path, H, W, META, light_channels=channels) as writer:
            writer.append(frame_index=0, timestamp_ns=1, ambient=np.zeros((H, W, 3), np.float32),
                          light=np.zeros((H, W, channels), np.float32))
        assert len(DecompositionTable(path)) == 1


@pytest.mark.parametrize(("ambient", "light", "needle"), [
    ((H, W, 1), (H, W, 1), "array 'ambient' has shape (8, 8, 1)"),
    ((4, 6, 3), (4, 6, 1), "array 'ambient' has shape (4, 6, 3)"),
    ((H, W, 3), (H, W, 2), "array 'light' has shape (8, 8, 2)"),
    ((H, W, 3), (4, 4, 1), "array 'light' has shape (4, 4, 1)"),
])
def test_arrays_that_do_not_fit_the_table_are_refused(tmp_path, ambient, light, needle):
    path = _table(tmp_path / "bad.parquet", ambient, light)
    with pytest.raises(InputError, match=needle.replace("(", r"\(").replace(")", r"\)")) as err:
        DecompositionTable(path)
    assert str(path) in str(err.value)
