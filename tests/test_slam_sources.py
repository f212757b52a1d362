"""Frame sources: relit-at-schedule frames and recorded frames, through the one response."""

from __future__ import annotations

import numpy as np
import pytest

from lightning_pipe.capture import capture_gray8
from lightning_pipe.errors import InputError
from lightning_pipe.frames import frame_writer
from lightning_pipe.relight import DecompositionTable, decomposition_writer, relight
from lightning_pipe.schedules import SCHEDULE_KIND
from lightning_pipe.sensor import SensorModel
from lightning_pipe.slam.sources import open_source
from lightning_pipe.store import TensorTableWriter

H, W, T = 12, 16, 5
INTR = {"fx": 20.0, "fy": 20.0, "cx": 7.5, "cy": 5.5}
STAMPS = 1_000_000_000 + np.arange(T, dtype=np.int64) * 100_000_000


def make_decomposition(path, stereo=False, meta_extra=None):
    rng = np.random.default_rng(0)
    meta = {"intrinsics": INTR, "light_colour": [1.0, 0.9, 0.8], "baseline_m": 0.1,
            "sensor": {"black_level": 64, "white_level": 4095}, **(meta_extra or {})}
    with decomposition_writer(path, H, W, meta, stereo=stereo) as w:
        for i in range(T):
            extra = {}
            if stereo:
                extra = {"ambient_right": rng.random((H, W, 3)) * 0.3,
                         "light_right": rng.random((H, W, 1))}
            w.append(frame_index=i, timestamp_ns=STAMPS[i], ambient=rng.random((H, W, 3)) * 0.3,
                     light=rng.random((H, W, 1)), **extra)
    return path


def _components(table):
    _, ambient, light = next(table.iter_components(batch_size=T))
    return ambient, light


def make_schedule(path, levels, frame_index=None, stamps=None, candidates=None):
    """A schedule file written raw (so that bad ones can be made too)."""
    n = len(levels)
    levels = np.asarray(levels, np.float64)
    candidates = np.unique(levels[np.isfinite(levels)]) if candidates is None else candidates
    index = np.array([int(np.argmin(np.abs(candidates - v))) if np.isfinite(v) else 0
                      for v in levels])
    columns = {"frame_index": "int32", "timestamp_ns": "int64", "level": "float32",
               "level_index": "int32"}
    with TensorTableWriter(path, SCHEDULE_KIND, [], columns,
                           {"name": "test", "levels": [float(c) for c in candidates]}) as w:
        for i in range(n):
            w.append(frame_index=int(np.arange(n)[i] if frame_index is None else frame_index[i]),
                     timestamp_ns=int((STAMPS[:n] if stamps is None else stamps)[i]),
                     level=float(levels[i]), level_index=int(index[i]))
    return path


def test_relit_frames_follow_the_schedule(tmp_path):
    dec = make_decomposition(tmp_path / "d.parquet")
    levels = [0.0, 0.3, 1.0, 0.5, 0.0]
    src = open_source(decomposition=dec, schedule=make_schedule(tmp_path / "s.parquet", levels))
    assert len(src) == T and src.fps() == 10 and src.intrinsics == INTR
    got = np.concatenate([g for _, g in src.iter_gray8(batch_size=2)])
    table = DecompositionTable(dec)
    sensor = SensorModel(black_level=64, white_level=4095)
    expected = np.stack([capture_gray8(relight(a, s, table.light_colour, levels[i], clip=False),
                                       sensor, None)
                         for i, (a, s) in enumerate(zip(*_components(table), strict=True))])
    assert np.array_equal(got, expected)
    assert np.allclose(src.levels, levels)
    npy = src.render_gray8(tmp_path / "left.npy")
    assert np.array_equal(np.load(npy), expected)


def test_sensor_noise_is_seeded_per_frame(tmp_path):
    dec = make_decomposition(tmp_path / "d.parquet")
    src = open_source(decomposition=dec, schedule=make_schedule(tmp_path / "s.parquet", [0.5] * T))
    clean = np.concatenate([g for _, g in src.iter_gray8()])
    a = np.concatenate([g for _, g in src.iter_gray8(noise_seed=1)])
    b = np.concatenate([g for _, g in src.iter_gray8(noise_seed=1)])
    c = np.concatenate([g for _, g in src.iter_gray8(noise_seed=2)])
    assert np.array_equal(a, b) and not np.array_equal(a, c) and not np.array_equal(a, clean)


def test_recorded_frames_and_stereo(tmp_path):
    path = tmp_path / "f.parquet"
    rng = np.random.default_rng(1)
    with frame_writer(path, H, W, {"intrinsics": INTR, "baseline_m": 0.1}, stereo=True) as w:
        for i in range(T):
            w.append(frame_index=i, timestamp_ns=STAMPS[i], level=0.25,
                     image=rng.random((H, W, 3)), image_right=rng.random((H, W, 3)),
                     tx=0.0, ty=0.0, tz=0.0, qx=0.0, qy=0.0, qz=0.0, qw=1.0)
    src = open_source(frames=path)
    assert src.stereo and src.baseline_m == 0.1 and np.allclose(src.levels, 0.25)
    left = np.concatenate([g for _, g in src.iter_gray8()])
    right = np.concatenate([g for _, g in src.iter_gray8(right=True)])
    assert left.shape == right.shape == (T, H, W) and not np.array_equal(left, right)


def test_mono_table_has_no_right_images(tmp_path):
    src = open_source(decomposition=make_decomposition(tmp_path / "d.parquet"),
                      schedule=make_schedule(tmp_path / "s.parquet", [0.5] * T))
    with pytest.raises(InputError, match="right"):
        next(src.iter_gray8(right=True))


@pytest.mark.parametrize("kind", ["short", "index", "stamp", "nan", "range", "column"])
def test_bad_schedules(tmp_path, kind):
    dec = make_decomposition(tmp_path / "d.parquet")
    sched = tmp_path / "s.parquet"
    levels = [0.5] * T
    if kind == "short":
        make_schedule(sched, levels[:3])
    elif kind == "index":
        make_schedule(sched, levels, frame_index=np.array([0, 1, 2, 4, 3], np.int32))
    elif kind == "stamp":
        make_schedule(sched, levels, stamps=STAMPS + 1)
    elif kind == "nan":
        make_schedule(sched, [0.5, np.nan, 0.5, 0.5, 0.5])
    elif kind == "range":
        make_schedule(sched, [0.5, 1.5, 0.5, 0.5, 0.5])
    else:
        with TensorTableWriter(sched, SCHEDULE_KIND, [], {"frame_index": "int32"},
                               {"levels": [0.5]}) as w:
            for i in range(T):
                w.append(frame_index=i)
    with pytest.raises(InputError) as info:
        open_source(decomposition=dec, schedule=sched)
    assert str(sched) in str(info.value)


def test_bad_metadata_and_files(tmp_path):
    dec = make_decomposition(tmp_path / "d.parquet", meta_extra={"intrinsics": {"fx": 1.0}})
    with pytest.raises(InputError, match="intrinsics.fy"):
        open_source(decomposition=dec, schedule=make_schedule(tmp_path / "s.parquet", [0.5] * T))
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"not parquet at all")
    with pytest.raises(InputError, match="junk.parquet"):
        open_source(frames=junk)
    with pytest.raises(InputError, match="junk.parquet: not a readable Parquet"):
        open_source(decomposition=make_decomposition(tmp_path / "d2.parquet"), schedule=junk)
    with pytest.raises(InputError, match="'decomposition' table, expected 'schedule'"):
        open_source(decomposition=dec, schedule=dec)
