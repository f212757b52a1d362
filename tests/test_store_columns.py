"""Scalar columns come out of their Arrow buffers exactly as pyarrow's own conversion gives
them (chunked, sliced, every numeric type), without importing pandas."""

import subprocess
import sys

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.store import scalar_column_to_numpy

NUMERIC = ["int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
           "float32", "float64"]


@settings(deadline=None)   # the first call's pyarrow conversion imports pandas
@given(st.sampled_from(NUMERIC), st.lists(st.lists(st.integers(0, 100), max_size=20),
                                          min_size=1, max_size=4),
       st.integers(0, 5))
def test_equals_pyarrow_conversion(dtype, chunks, cut):
    arrays = [pa.array(np.asarray(c, dtype=dtype), type=pa.from_numpy_dtype(np.dtype(dtype)))
              for c in chunks]
    column = pa.chunked_array(arrays, type=arrays[0].type)
    column = column.slice(min(cut, len(column)))          # a chunk with an offset
    out = scalar_column_to_numpy(column)
    expected = column.to_numpy()
    assert out.dtype == expected.dtype
    np.testing.assert_array_equal(out, expected)
    out[...] = 0                                           # a writable copy, not a view


def test_nulls_and_other_types_take_pyarrow_conversion():
    with_null = pa.chunked_array([pa.array([1.0, None, 3.0])])
    np.testing.assert_array_equal(scalar_column_to_numpy(with_null), [1.0, np.nan, 3.0])
    strings = pa.chunked_array([pa.array(["a", "b"])])
    assert list(scalar_column_to_numpy(strings)) == ["a", "b"]


@pytest.mark.parametrize("dtype", ["int64", "float64"])
def test_reading_a_column_does_not_import_pandas(tmp_path, dtype):
    import pyarrow.parquet as pq

    path = tmp_path / "t.parquet"
    pq.write_table(pa.table({"x": pa.array(np.arange(5, dtype=dtype))}), path)
    code = ("import sys, pyarrow.parquet as pq\n"
            "from lightning_pipe.store import scalar_column_to_numpy\n"
            f"v = scalar_column_to_numpy(pq.ParquetFile({str(path)!r}).read(columns=['x']).column('x'))\n"
            "assert list(v) == [0, 1, 2, 3, 4]\n"
            "print('pandas' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
