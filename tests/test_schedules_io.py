"""Schedule files: round trip, names of constant schedules, refusal of bad files."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.levels import constant_level, constant_name
from lightning_pipe.oracle.baselines import constant_schedule
from lightning_pipe.schedules import Schedule, read_schedule, write_schedule

LEVELS = np.round(np.linspace(0, 1, 11), 1).astype(np.float32)


def _schedule(n=5, **terms) -> Schedule:
    return Schedule("oracle", np.arange(n), np.arange(n) * 100, np.arange(n) % 11, LEVELS,
                    terms, {"weights": {"lambda_D": 1.0}})


def test_round_trip_with_terms(tmp_path):
    s = _schedule(D=np.linspace(0, 1, 5), match_next=np.array([0.1, 0.2, 0.3, 0.4, np.nan]))
    write_schedule(tmp_path / "s.parquet", s)
    back = read_schedule(tmp_path / "s.parquet", LEVELS)
    assert back.name == "oracle" and back.parameters == {"weights": {"lambda_D": 1.0}}
    assert back.frame_index.dtype == np.int32 and back.timestamp_ns.dtype == np.int64
    assert np.array_equal(back.level_index, s.level_index)
    assert np.allclose(back.level, LEVELS[np.arange(5)])
    assert np.allclose(back.terms["D"], s.terms["D"])
    assert np.isnan(back.terms["match_next"][-1])
    schema = pq.read_schema(tmp_path / "s.parquet")
    assert schema.field("level").type == pa.float32()
    assert schema.field("level_index").type == pa.int32()
    meta = json.loads(schema.metadata[b"lightning_pipe"])
    assert meta["kind"] == "schedule" and meta["levels"] == pytest.approx(LEVELS.tolist())


def test_reads_plain_parquet_written_by_others(tmp_path):
    table = pa.table({"frame_index": pa.array([0, 1], pa.int32()),
                      "timestamp_ns": pa.array([0, 5], pa.int64()),
                      "level": pa.array([0.2, 0.3], pa.float32()),
                      "level_index": pa.array([2, 3], pa.int32())})
    meta = {"kind": "schedule", "name": "ilc", "levels": LEVELS.tolist(), "parameters": {}}
    pq.write_table(table.replace_schema_metadata({b"lightning_pipe": json.dumps(meta)}),
                   tmp_path / "ilc.parquet")
    s = read_schedule(tmp_path / "ilc.parquet", LEVELS)
    assert s.name == "ilc" and s.level_index.tolist() == [2, 3]


def test_a_schedule_out_of_frame_order_is_refused_when_made_not_when_read():
    with pytest.raises(ValueError, match="not strictly increasing"):
        Schedule("y", [2, 1], [0, 1], [0, 0], LEVELS)


def test_constant_names():
    assert constant_name(0.5) == "const050" and constant_name(0.0) == "const000"
    assert constant_name(1.0) == "const100"
    # the float32 levels of tables and Params are the same names (0.3 is 0.30000001 there)
    assert [constant_name(k) for k in np.linspace(0, 1, 11, dtype=np.float32)] == \
        [f"const{10 * i:03d}" for i in range(11)]
    with pytest.raises(ConfigError, match="whole percent"):
        constant_name(0.305)
    assert constant_level("const070") == pytest.approx(0.7)
    for bad in ("const50", "const101", "oracle", "const0500"):
        with pytest.raises(ConfigError):
            constant_level(bad)
    s = constant_schedule(0.7, LEVELS, np.arange(3), np.arange(3))
    assert s.name == "const070" and s.level_index.tolist() == [7, 7, 7]
    with pytest.raises(ConfigError, match="not one of the levels"):
        constant_schedule(0.75, LEVELS, np.arange(3), np.arange(3))


def test_bad_schedule_files_are_refused(tmp_path):
    write_schedule(tmp_path / "s.parquet", _schedule())
    with pytest.raises(InputError, match="levels"):
        read_schedule(tmp_path / "s.parquet", [0.0, 0.5, 1.0])
    with pytest.raises(InputError, match="does not exist"):
        read_schedule(tmp_path / "missing.parquet")
    (tmp_path / "junk.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(InputError, match="Parquet"):
        read_schedule(tmp_path / "junk.parquet")

    def plain(name, **cols):
        base = {"frame_index": pa.array([0, 1], pa.int32()),
                "timestamp_ns": pa.array([0, 5], pa.int64()),
                "level": pa.array([0.2, 0.3], pa.float32()),
                "level_index": pa.array([2, 3], pa.int32())}
        base.update(cols)
        base = {k: v for k, v in base.items() if v is not None}
        meta = {"kind": "schedule", "name": name, "levels": LEVELS.tolist()}
        pq.write_table(pa.table(base).replace_schema_metadata(
            {b"lightning_pipe": json.dumps(meta)}), tmp_path / f"{name}.parquet")
        return tmp_path / f"{name}.parquet"

    with pytest.raises(InputError, match="lacks columns"):
        read_schedule(plain("nolevel", level=None))
    with pytest.raises(InputError, match="is not level"):
        read_schedule(plain("mismatch", level=pa.array([0.2, 0.9], pa.float32())))
    with pytest.raises(InputError, match="outside"):
        read_schedule(plain("range", level_index=pa.array([2, 30], pa.int32())))
    with pytest.raises(InputError, match="NaN"):
        read_schedule(plain("nan", level=pa.array([0.2, float("nan")], pa.float32())))
    with pytest.raises(InputError, match="increasing"):
        read_schedule(plain("order", frame_index=pa.array([1, 0], pa.int32())))


def test_schedule_checks_its_columns():
    with pytest.raises(ValueError, match="different lengths"):
        Schedule("x", np.arange(3), np.arange(2), np.zeros(3), LEVELS)
    with pytest.raises(ValueError, match="outside"):
        Schedule("x", np.arange(2), np.arange(2), np.array([0, 11]), LEVELS)


def test_level_key_joins_float32_levels_and_config_floats():
    from lightning_pipe.levels import level_key

    assert float(np.float32(0.3)) != 0.3 and level_key(np.float32(0.3)) == level_key(0.3) == 0.3
    assert level_key(0.25) != level_key(0.26)
