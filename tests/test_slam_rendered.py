"""A condition's frames rendered once (``slam-render``) and read by every repeat."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fixtures.slam import Corridor

from lightning_pipe.cli import main
from lightning_pipe.errors import InputError
from lightning_pipe.oracle.baselines import constant_schedule
from lightning_pipe.relight import decomposition_writer
from lightning_pipe.schedules import write_schedule
from lightning_pipe.slam import runner
from lightning_pipe.slam.rendered import open_rendered
from lightning_pipe.slam.settings import slam_params
from lightning_pipe.slam.sources import open_source

N = 6
CORRIDOR = Corridor(width=32, height=24, focal=24.0)
LEVELS = np.round(np.arange(11) * 0.1, 1)


@pytest.fixture
def condition(tmp_path):
    stamps = 1_000_000_000 + np.arange(N, dtype=np.int64) * 100_000_000
    meta = {"intrinsics": CORRIDOR.intrinsics, "baseline_m": CORRIDOR.baseline_m,
            "light_colour": [1.0, 0.9, 0.8], "capture_level": 0.5}
    dec = tmp_path / "dec.parquet"
    rights = CORRIDOR.frames(N, right=True)
    with decomposition_writer(dec, CORRIDOR.height, CORRIDOR.width, meta, stereo=True) as w:
        for i, (_, ambient, light) in enumerate(CORRIDOR.frames(N)):
            _, ar, lr = next(rights)
            w.append(frame_index=i, timestamp_ns=stamps[i], ambient=ambient, light=light,
                     ambient_right=ar, light_right=lr)
    schedules = {}
    for level in (0.3, 0.8):
        schedules[level] = write_schedule(tmp_path / f"sched{level}.parquet", constant_schedule(
            level, LEVELS, np.arange(N), stamps))
    return dec, schedules


def test_rendered_frames_are_the_ones_a_run_renders_itself(condition, tmp_path):
    dec, schedules = condition
    params = slam_params({"mode": "stereo"})
    source = open_source(decomposition=dec, schedule=schedules[0.3])
    frames = runner.render_condition(source, tmp_path / "rendered", params)
    assert frames.right is not None
    seed = runner.capture_noise_seed(source, params)
    assert seed == params["seed"]
    own_left = source.render_gray8(tmp_path / "own_left.npy", noise_seed=seed)
    own_right = source.render_gray8(tmp_path / "own_right.npy", right=True, noise_seed=seed)
    assert np.array_equal(np.load(frames.left), np.load(own_left))
    assert np.array_equal(np.load(frames.right), np.load(own_right))
    again = open_rendered(tmp_path / "rendered", source, stereo=True, noise_seed=seed)
    assert again == frames


def test_a_killed_render_leaves_nothing_behind_the_next(condition, tmp_path):
    """A render killed outright leaves its temporary (full-size frames); the next render of
    the same folder removes it."""
    dec, schedules = condition
    dead = tmp_path / ".rendered.tmp-999999999"
    dead.mkdir()
    (dead / "left.npy").write_bytes(b"partial")
    runner.render_condition(open_source(decomposition=dec, schedule=schedules[0.3]),
                            tmp_path / "rendered", slam_params({}))
    assert not dead.exists() and (tmp_path / "rendered" / "left.npy").is_file()


def test_frames_of_another_schedule_are_refused(condition, tmp_path):
    dec, schedules = condition
    params = slam_params({"mode": "stereo"})
    runner.render_condition(open_source(decomposition=dec, schedule=schedules[0.3]),
                            tmp_path / "rendered", params)
    other = open_source(decomposition=dec, schedule=schedules[0.8])
    with pytest.raises(InputError, match="levels_sha1"):
        open_rendered(tmp_path / "rendered", other, stereo=True, noise_seed=params["seed"])
    with pytest.raises(InputError, match="noise_seed"):
        open_rendered(tmp_path / "rendered", open_source(decomposition=dec,
                                                         schedule=schedules[0.3]),
                      stereo=True, noise_seed=None)
    # a run given the wrong frames writes nothing
    out = tmp_path / "run0"
    with pytest.raises(InputError, match="rendered from other input"):
        runner.run_slam(other, out, params, vocab=tmp_path / "unused.txt",
                        rendered=tmp_path / "rendered")
    assert not out.exists()


def test_damaged_rendered_directories_are_refused(condition, tmp_path):
    dec, schedules = condition
    params = slam_params({"mode": "stereo"})
    source = open_source(decomposition=dec, schedule=schedules[0.3])
    seed = params["seed"]
    with pytest.raises(InputError, match="not a rendered-frames directory"):
        open_rendered(tmp_path, source, stereo=True, noise_seed=seed)
    frames = runner.render_condition(source, tmp_path / "r", params)
    assert frames.right is not None
    frames.right.write_bytes(frames.right.read_bytes()[:200])        # truncated
    with pytest.raises(InputError, match="right frames"):
        open_rendered(tmp_path / "r", source, stereo=True, noise_seed=seed)
    (tmp_path / "r" / "render.json").write_text("{not json")
    with pytest.raises(InputError, match="corrupt record"):
        open_rendered(tmp_path / "r", source, stereo=True, noise_seed=seed)


def test_slam_render_command(condition, tmp_path):
    dec, schedules = condition
    out = tmp_path / "rendered"
    assert main(["slam-render", "--decomposition", str(dec), "--schedule",
                 str(schedules[0.8]), "--out", str(out),
                 "--params", json.dumps({"mode": "mono"})]) == 0
    record = json.loads((out / "render.json").read_text())
    assert record["stereo"] is False and record["frames"] == N
    assert not (out / "right.npy").exists()
    # a bad command line is a one-line error and writes nothing
    bad = tmp_path / "bad"
    assert main(["slam-render", "--decomposition", str(dec), "--out", str(bad)]) != 0
    assert main(["slam-render", "--decomposition", str(dec), "--schedule", str(schedules[0.8]),
                 "--out", str(dec)]) != 0
    assert not bad.exists() and dec.is_file()
