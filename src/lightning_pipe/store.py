"""Parquet tables whose rows carry fixed-shape arrays (frames, decompositions, ...).

One row per frame. Scalar columns are ordinary Parquet columns; each array column holds
the row's array as little-endian raw bytes of a fixed dtype and shape, declared in the
file's key-value metadata under ``lightning_pipe``. Writing streams row groups, reading
streams batches, so memory is bounded by a batch whatever the sequence length.
The layout of every table kind is documented in ``docs/formats.md``.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lightning_pipe import __version__
from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError

METADATA_KEY = b"lightning_pipe"
SCHEMA_VERSION = 1

_SCALAR_TYPES: dict[str, pa.DataType] = {
    "int32": pa.int32(),
    "int64": pa.int64(),
    "float32": pa.float32(),
    "float64": pa.float64(),
    "string": pa.string(),
}


@dataclass(frozen=True)
class ArraySpec:
    """An array column: every row holds one array of ``shape`` and ``dtype``."""

    name: str
    shape: tuple[int, ...]
    dtype: str = "float16"
    nullable: bool = False

    @property
    def nbytes(self) -> int:
        return int(np.prod(self.shape)) * np.dtype(self.dtype).itemsize

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "shape": list(self.shape), "dtype": self.dtype,
                "nullable": self.nullable}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> ArraySpec:
        return cls(str(d["name"]), tuple(int(s) for s in d["shape"]), str(d["dtype"]),
                   bool(d.get("nullable", False)))


class TensorTableWriter:
    """Stream rows into a Parquet file that appears atomically when closed cleanly.

    Use as a context manager; an exception inside the block leaves no file behind.
    """

    def __init__(
        self,
        path: str | Path,
        kind: str,
        arrays: Sequence[ArraySpec],
        scalars: Mapping[str, str],
        metadata: Mapping[str, Any] | None = None,
        rows_per_group: int = 16,
    ):
        self.path = Path(path)
        self.kind = kind
        self.arrays = list(arrays)
        self.scalars = dict(scalars)
        for name, type_name in self.scalars.items():
            if type_name not in _SCALAR_TYPES:
                raise ValueError(f"scalar column {name}: unknown type {type_name}")
        meta = {
            "schema_version": SCHEMA_VERSION,
            "kind": kind,
            "package_version": __version__,
            "arrays": [a.to_json() for a in self.arrays],
            **(dict(metadata) if metadata else {}),
        }
        fields = [pa.field(n, _SCALAR_TYPES[t], nullable=False) for n, t in self.scalars.items()]
        fields += [pa.field(a.name, pa.binary(), nullable=a.nullable) for a in self.arrays]
        self.schema = pa.schema(fields, metadata={METADATA_KEY: json.dumps(meta).encode()})
        self.rows_per_group = rows_per_group
        self._buffer: list[dict[str, Any]] = []
        self._ctx: contextlib.AbstractContextManager[Path] | None = None
        self._writer: pq.ParquetWriter | None = None
        self.rows_written = 0

    def __enter__(self) -> TensorTableWriter:
        ctx = atomic_path(self.path)
        tmp = ctx.__enter__()
        self._ctx = ctx
        # page checksums: a flipped byte in a page is an error on reading, not other pixels
        self._writer = pq.ParquetWriter(tmp, self.schema, compression="zstd",
                                        write_page_checksum=True)
        return self

    def append(self, **values: Any) -> None:
        """Add one row: every scalar column and every non-nullable array by name."""
        row: dict[str, Any] = {}
        for name in self.scalars:
            if name not in values:
                raise ValueError(f"{self.path}: row lacks scalar column {name}")
            row[name] = values[name]
        for spec in self.arrays:
            value = values.get(spec.name)
            if value is None:
                if not spec.nullable:
                    raise ValueError(f"{self.path}: row lacks array column {spec.name}")
                row[spec.name] = None
                continue
            arr = np.asarray(value)
            if arr.shape != spec.shape:
                raise ValueError(
                    f"{self.path}: array {spec.name} has shape {arr.shape}, expected {spec.shape}"
                )
            row[spec.name] = np.ascontiguousarray(arr, dtype=np.dtype(spec.dtype).newbyteorder("<")).tobytes()
        self._buffer.append(row)
        if len(self._buffer) >= self.rows_per_group:
            self._flush()

    def _flush(self) -> None:
        if not self._buffer or self._writer is None:
            return
        columns = {name: [r[name] for r in self._buffer] for name in self.schema.names}
        self._writer.write_table(pa.Table.from_pydict(columns, schema=self.schema))
        self.rows_written += len(self._buffer)
        self._buffer.clear()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        assert self._ctx is not None and self._writer is not None
        try:
            if exc_type is None:
                self._flush()
            self._writer.close()
        except BaseException as failed:
            # the last row group or the footer failed (a bad value, a full disk, a signal):
            # the temporary is half a table, so it must not be moved into place
            self._ctx.__exit__(type(failed), failed, failed.__traceback__)
            raise
        self._ctx.__exit__(exc_type, exc, tb)


_NUMPY_OF_ARROW = {pa.int8(): np.int8, pa.int16(): np.int16, pa.int32(): np.int32,
                   pa.int64(): np.int64, pa.uint8(): np.uint8, pa.uint16(): np.uint16,
                   pa.uint32(): np.uint32, pa.uint64(): np.uint64, pa.float32(): np.float32,
                   pa.float64(): np.float64}


def image_size(reader: TensorTableReader) -> tuple[int, int]:
    """(height, width) of an image table from its metadata, refused in one line naming the
    file unless both are positive integers (a bare ``KeyError: 'height'`` said neither)."""
    height, width = reader.metadata.get("height"), reader.metadata.get("width")
    if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in (height, width)):
        raise InputError(reader.path, f"metadata height and width must be positive integers, "
                                      f"got {height!r} and {width!r}")
    return int(height), int(width)  # type: ignore[arg-type]


def scalar_column_to_numpy(column: pa.ChunkedArray) -> np.ndarray:
    """A numeric column as a numpy array, read from its Arrow buffers.

    Why not ``to_numpy()``: pyarrow imports pandas for it (0.4 s), which every short-lived
    command that opens a table paid, each SLAM run among them. Columns with nulls or of
    other types take pyarrow's own conversion.
    """
    dtype = _NUMPY_OF_ARROW.get(column.type)
    if dtype is None or column.null_count:
        return np.asarray(column.to_numpy())
    parts = []
    for chunk in column.chunks:
        data = chunk.buffers()[1]
        itemsize = np.dtype(dtype).itemsize
        parts.append(np.frombuffer(data, dtype=dtype, count=len(chunk),
                                   offset=chunk.offset * itemsize) if data is not None and
                     len(chunk) else np.empty(0, dtype))
    return np.concatenate(parts) if parts else np.empty(0, dtype)


class TensorTableReader:
    """Read a table written by :class:`TensorTableWriter`, checking what it claims to be."""

    def __init__(self, path: str | Path, kind: str | None = None):
        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(self.path, "file does not exist")
        try:
            self._file = pq.ParquetFile(self.path, page_checksum_verification=True)
        except (pa.ArrowException, OSError, ValueError) as exc:  # also undecodable metadata
            raise InputError(self.path, f"not a readable Parquet file ({exc})") from exc
        raw = (self._file.schema_arrow.metadata or {}).get(METADATA_KEY)
        if raw is None:
            raise InputError(self.path, "Parquet file has no lightning_pipe metadata")
        try:
            self.metadata: dict[str, Any] = json.loads(raw)
        except ValueError as exc:  # JSONDecodeError, or bytes that are not UTF-8
            raise InputError(self.path, f"corrupt lightning_pipe metadata ({exc})") from exc
        if not isinstance(self.metadata, dict):
            raise InputError(self.path, "corrupt lightning_pipe metadata (not a JSON object)")
        if kind is not None and self.metadata.get("kind") != kind:
            raise InputError(
                self.path, f"holds a '{self.metadata.get('kind')}' table, expected '{kind}'"
            )
        self.kind = self.metadata.get("kind")
        try:
            self.arrays = {a["name"]: ArraySpec.from_json(a)
                           for a in self.metadata.get("arrays", [])}
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(self.path, f"corrupt lightning_pipe metadata: an array entry "
                                        f"lacks or mistypes {exc}") from exc
        self.num_rows = self._file.metadata.num_rows

    def __len__(self) -> int:
        return int(self.num_rows)

    def column(self, name: str) -> np.ndarray:
        """A whole scalar column (cheap: array columns are not read)."""
        if name in self.arrays:
            raise ValueError(f"{name} is an array column; use iter_batches or take")
        if name not in self._file.schema_arrow.names:
            raise InputError(self.path, f"has no column '{name}'")
        with self._reading():
            values = scalar_column_to_numpy(self._file.read(columns=[name]).column(name))
        self._check_rows(len(values))
        return values

    def _check_rows(self, rows: int) -> None:
        """A damaged page header can make a page decode to fewer values than the footer
        counts; that is corruption, not a shorter table."""
        if rows != self.num_rows:
            raise InputError(self.path, f"corrupt Parquet data: read {rows} rows, the footer "
                                        f"says {self.num_rows}")

    @contextlib.contextmanager
    def _reading(self) -> Iterator[None]:
        """A damaged page (a checksum that fails, a page that does not decode) is an
        InputError naming the file, not a bare Arrow error without it."""
        try:
            yield
        except (OSError, pa.ArrowException) as exc:
            raise InputError(self.path, f"corrupt Parquet data ({type(exc).__name__}: "
                                        f"{exc})") from exc

    def _decode(self, name: str, values: pa.Array) -> np.ndarray:
        spec = self.arrays[name]
        out = np.full((len(values), *spec.shape), np.nan, dtype=np.float32) \
            if spec.nullable else np.empty((len(values), *spec.shape), dtype=spec.dtype)
        for i, buf in enumerate(values.to_pylist()):
            if buf is None:
                if not spec.nullable:
                    raise InputError(self.path, f"row {i}: array {name} is missing")
                continue
            if len(buf) != spec.nbytes:
                raise InputError(
                    self.path,
                    f"array {name} holds {len(buf)} bytes, expected {spec.nbytes} for shape {spec.shape}",
                )
            out[i] = np.frombuffer(buf, dtype=np.dtype(spec.dtype).newbyteorder("<")).reshape(spec.shape)
        return out

    def iter_batches(
        self, names: Sequence[str], batch_size: int = 16
    ) -> Iterator[dict[str, np.ndarray]]:
        """Yield dicts of column name -> stacked values, ``batch_size`` rows at a time."""
        for name in names:
            if name not in self._file.schema_arrow.names:
                raise InputError(self.path, f"has no column '{name}'")
        batches = self._file.iter_batches(batch_size=batch_size, columns=list(names))
        rows = 0
        while True:
            with self._reading():
                batch = next(batches, None)
            if batch is None:
                self._check_rows(rows)
                return
            rows += batch.num_rows
            yield {
                name: self._decode(name, batch.column(name)) if name in self.arrays
                else batch.column(name).to_numpy(zero_copy_only=False)
                for name in names
            }

    def take(self, rows: Sequence[int] | np.ndarray, names: Sequence[str]
             ) -> dict[str, np.ndarray]:
        """Random access to a few rows (reads only the row groups that hold them)."""
        rows = [int(r) for r in rows]
        if any(r < 0 or r >= self.num_rows for r in rows):
            raise IndexError(f"{self.path}: row index out of range 0..{self.num_rows - 1}")
        starts = np.cumsum([0] + [self._file.metadata.row_group(g).num_rows
                                  for g in range(self._file.num_row_groups)])
        groups = sorted({int(np.searchsorted(starts, r, side="right") - 1) for r in rows})
        with self._reading():
            table = self._file.read_row_groups(groups, columns=list(names))
        offsets = {g: int(starts[g]) for g in groups}
        base, position = [], 0
        for g in groups:
            base.append((offsets[g], position))
            position += self._file.metadata.row_group(g).num_rows
        local = []
        for r in rows:
            for start, pos in reversed(base):
                if r >= start:
                    local.append(pos + r - start)
                    break
        picked = table.take(pa.array(local))
        return {
            name: self._decode(name, picked.column(name).combine_chunks()) if name in self.arrays
            else picked.column(name).to_numpy()
            for name in names
        }
