"""bench/tracking_knee.py: the knee is where every bin from there up tracks, and a finished
job's constant runs are read with each cache level named as its constant condition."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import tracking_knee as tk  # noqa: E402


def _run(tmp_path: Path, name: str, states: list[str]) -> Path:
    run = tmp_path / name
    run.mkdir()
    lines = ["frame_index,timestamp_s,state,tracked_points"]
    lines += [f"{i},{1.0 + 0.1 * i:.1f},{s},10" for i, s in enumerate(states)]
    (run / "states.csv").write_text("\n".join(lines) + "\n")
    return run


@pytest.mark.parametrize(("shares", "expected"), [
    ([0.3, 0.7, 0.96, 0.99], 0.03),
    ([0.3, 0.96, 0.94, 0.99], 0.04),   # a later dip moves the knee past it
    ([0.3, 0.5, 0.6, 0.7], None),
])
def test_knee_is_where_every_bin_from_there_up_tracks(shares, expected):
    edges = [0.0, 0.01, 0.02, 0.03, 0.04]
    rows = [(lo, hi, 10, s) for lo, hi, s in zip(edges[:-1], edges[1:], shares, strict=True)]
    assert tk.knee(rows, 0.95) == expected


def test_level_samples_pair_each_level_s_m_with_its_constant_runs(tmp_path: Path):
    """The cache stores levels as float32 (0.3 is 0.30000001): they still name const030."""
    from lightning_pipe.scores.cache import SCORES_FORMAT, ScoreChunk, write_scores

    levels = np.asarray([0.0, 0.3, 1.0], np.float32)
    frames = 3
    d = np.zeros((frames, 3), np.float32)
    m = np.zeros((frames - 1, 3, 3), np.float32)
    m[:, 1, 1], m[:, 2, 2] = 0.05, 0.2
    (tmp_path / "scores").mkdir()
    write_scores(tmp_path / "scores" / "s.npz",
                 ScoreChunk(d, m, levels, 0, frames,
                            {"format": SCORES_FORMAT, "input": {"frames": frames}}))
    root = tmp_path / "slam" / "s"
    for name, states in (("const030", ["OK", "LOST", "OK"]), ("const100", ["OK", "OK", "OK"])):
        (root / name).mkdir(parents=True)
        _run(root / name, "run0", states)
    m_values, tracked = tk.level_samples(tmp_path, "s", min_run=1)   # const000: no runs, out
    np.testing.assert_allclose(m_values, [0.05, 0.05, 0.2, 0.2])
    np.testing.assert_allclose(tracked, [1.0, 0.0, 1.0, 1.0])
    # at the evaluation's 10 OK frames in a row, these 3-frame runs track nothing
    np.testing.assert_allclose(tk.level_samples(tmp_path, "s")[1], np.zeros(4))
    assert tk.binned(m_values, tracked)[0][:2] == (0.04, 0.06)  # the schema's bins
