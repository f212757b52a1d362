"""Frames holding NaN or infinity are refused where they are read, by every command.

A NaN pixel passes the camera model's clip unnoticed and leaves the 8-bit conversion as
black: without the check at the readers, ``slam-render`` and ``schedule-feedback`` (used
alone, outside the pipeline whose score caches refused such frames) took them as images.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from fixtures.slam import Corridor

from lightning_pipe.cli import main
from lightning_pipe.errors import InputError, refuse_non_finite
from lightning_pipe.frames import FrameTable, frame_writer
from lightning_pipe.oracle.baselines import constant_schedule
from lightning_pipe.relight import DecompositionTable, decomposition_writer
from lightning_pipe.schedules import write_schedule

N = 6
CORRIDOR = Corridor(width=32, height=24, focal=24.0)
LEVELS = np.round(np.arange(11) * 0.1, 1).tolist()
STAMPS = 1_000_000_000 + np.arange(N, dtype=np.int64) * 100_000_000
META = {"intrinsics": CORRIDOR.intrinsics, "baseline_m": CORRIDOR.baseline_m,
        "light_colour": [1.0, 0.9, 0.8], "capture_level": 0.5}


def test_refuse_non_finite_names_the_first_bad_row_and_array():
    good = np.zeros((3, 2, 2), np.float32)
    refuse_non_finite("t.parquet", [7, 8, 9], "frame", ambient=good, light=good)
    for bad_value in (np.nan, np.inf, -np.inf):
        bad = good.copy()
        bad[2, 1, 0] = bad_value
        bad_too = good.copy()
        bad_too[1, 0, 0] = bad_value
        with pytest.raises(InputError, match=r"^t\.parquet: frame 9: light holds NaN"):
            refuse_non_finite("t.parquet", [7, 8, 9], "frame", ambient=good, light=bad)
        with pytest.raises(InputError, match="frame 8: ambient"):
            refuse_non_finite("t.parquet", [7, 8, 9], "frame", ambient=bad_too, light=bad)


def _decomposition(path, bad_frame=None, right=False):
    rights = CORRIDOR.frames(N, right=True)
    with decomposition_writer(path, CORRIDOR.height, CORRIDOR.width, META, stereo=True) as w:
        for i, (_, ambient, light) in enumerate(CORRIDOR.frames(N)):
            _, ambient_right, light_right = next(rights)
            if i == bad_frame:
                (light_right if right else ambient)[3, 4, 0] = np.nan
            w.append(frame_index=i, timestamp_ns=STAMPS[i], ambient=ambient, light=light,
                     ambient_right=ambient_right, light_right=light_right)
    return path


def _frames(path, bad_frame=None):
    with frame_writer(path, CORRIDOR.height, CORRIDOR.width, META) as w:
        for i, (_, ambient, light) in enumerate(CORRIDOR.frames(N)):
            image = np.clip(ambient + 0.5 * light, 0, 1).astype(np.float32)
            if i == bad_frame:
                image[1, 1, 1] = np.inf
            w.append(frame_index=i, timestamp_ns=STAMPS[i], level=0.5, image=image,
                     tx=0.0, ty=0.0, tz=0.0, qx=0.0, qy=0.0, qz=0.0, qw=1.0)
    return path


def _schedule(path):
    return write_schedule(path, constant_schedule(0.5, np.asarray(LEVELS), np.arange(N), STAMPS))


def test_the_readers_refuse_nan_frames(tmp_path):
    table = DecompositionTable(_decomposition(tmp_path / "d.parquet", bad_frame=4))
    with pytest.raises(InputError, match="frame 4: ambient holds NaN"):
        list(table.iter_components(batch_size=2))
    assert len(list(table.iter_components(batch_size=2, stop=4))) == 2  # frames 0-3 are fine
    with pytest.raises(InputError, match="frame 4: ambient holds NaN"):
        table.relit_at([1, 4], [0.5, 0.5])
    assert table.relit_at([1, 3], [0.5, 0.5]).shape == (2, CORRIDOR.height, CORRIDOR.width, 3)
    with pytest.raises(ValueError, match="2 rows but 1 levels"):  # not one level for all
        table.relit_at([1, 3], [0.5])
    right = DecompositionTable(_decomposition(tmp_path / "r.parquet", bad_frame=2, right=True))
    list(right.iter_components())  # the left camera is fine
    with pytest.raises(InputError, match="frame 2: light_right holds NaN"):
        list(right.iter_components(right=True))
    frames = FrameTable(_frames(tmp_path / "f.parquet", bad_frame=5))
    with pytest.raises(InputError, match="frame 5: image holds NaN or infinite"):
        list(frames.iter_images(batch_size=4))
    with pytest.raises(InputError, match="frame 5: image"):
        frames.images([0, 5])


@pytest.mark.parametrize("right", [False, True])
def test_slam_render_refuses_a_nan_decomposition_and_writes_nothing(tmp_path, capsys, right):
    dec = _decomposition(tmp_path / "dec.parquet", bad_frame=3, right=right)
    schedule = _schedule(tmp_path / "s.parquet")
    out = tmp_path / "rendered"
    before = dec.read_bytes()
    assert main(["slam-render", "--decomposition", str(dec), "--schedule", str(schedule),
                 "--out", str(out), "--params", json.dumps({"mode": "stereo"})]) == 2
    err = capsys.readouterr().err
    assert f"lightning-pipe slam-render: error: {dec}: frame 3: " in err and "holds NaN" in err
    assert not out.exists() and not list(tmp_path.glob(".rendered*"))
    assert dec.read_bytes() == before


def test_slam_render_refuses_a_frame_table_with_infinity(tmp_path, capsys):
    frames = _frames(tmp_path / "f.parquet", bad_frame=2)
    out = tmp_path / "rendered"
    assert main(["slam-render", "--frames", str(frames), "--out", str(out),
                 "--params", json.dumps({"mode": "mono"})]) == 2
    assert f"{frames}: frame 2: image holds NaN or infinite values" in capsys.readouterr().err
    assert not out.exists()
    good = _frames(tmp_path / "g.parquet")
    assert main(["slam-render", "--frames", str(good), "--out", str(out),
                 "--params", json.dumps({"mode": "mono"})]) == 0
    assert np.load(out / "left.npy").shape == (N, CORRIDOR.height, CORRIDOR.width)


def test_schedule_feedback_refuses_a_nan_decomposition(tmp_path, capsys):
    dec = _decomposition(tmp_path / "dec.parquet", bad_frame=1)
    out = tmp_path / "feedback.parquet"
    params = json.dumps({"levels": LEVELS})
    assert main(["schedule-feedback", "--decomposition", str(dec), "--out", str(out),
                 "--params", params]) == 2
    assert f"{dec}: frame 1: ambient holds NaN" in capsys.readouterr().err
    assert not out.exists()
    good = _decomposition(tmp_path / "good.parquet")
    assert main(["schedule-feedback", "--decomposition", str(good), "--out", str(out),
                 "--params", params]) == 0
