"""Score caches: chunking covers every pair once, chunked == unchunked, merge and load checks."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fixtures.scores import write_synthetic_decomposition
from hypothesis import given
from hypothesis import strategies as st

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.scores.cache import (
    ScoreChunk,
    chunk_bounds,
    load_cache,
    merge_chunks,
    read_scores,
    write_scores,
)

# Small but real: 96x72 frames, 3 levels, a cheap scorer grid and few ORB features.
PARAMS = {"levels": [0.0, 0.5, 1.0], "seed": 3, "batch_frames": 2,
          "scorer": {"cell": 8}, "matcher": {"nfeatures": 150, "nlevels": 3, "patch_size": 15}}


@given(st.integers(2, 300), st.data())
def test_chunks_cover_every_pair_exactly_once(n_frames, data):
    count = data.draw(st.integers(1, min(n_frames - 1, 12)))
    pairs, frames = [], set()
    for i in range(count):
        start, stop = chunk_bounds(n_frames, i, count)
        assert stop - start >= 2
        pairs += list(range(start, stop - 1))
        frames |= set(range(start, stop))
        if i:
            assert start == chunk_bounds(n_frames, i - 1, count)[1] - 1  # shared boundary
    assert pairs == list(range(n_frames - 1))
    assert frames == set(range(n_frames))


def test_chunk_bounds_refuse_bad_requests():
    assert chunk_bounds(1, 0, 1) == (0, 1)
    with pytest.raises(ConfigError, match="chunks"):
        chunk_bounds(5, 0, 5)  # 4 pairs cannot make 5 chunks
    with pytest.raises(ConfigError, match="chunk"):
        chunk_bounds(5, 2, 2)
    with pytest.raises(ConfigError, match="chunks"):
        chunk_bounds(1, 0, 2)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A decomposition, its unchunked cache and its three chunks (computed once)."""
    d = tmp_path_factory.mktemp("cache")
    relit = write_synthetic_decomposition(d / "relit.parquet", frames=7, height=72, width=96,
                                          ambient=0.02, light_gain=2.0)
    common = ["--decomposition", str(relit), "--params", json.dumps(PARAMS), "--no-progress"]
    assert main(["scores", "--out", str(d / "full.npz"), *common]) == 0
    for i in range(3):
        assert main(["scores", "--out", str(d / f"chunk{i}.npz"), "--chunk", str(i),
                     "--chunks", "3", *common]) == 0
    return d, relit


def test_stability_scores_of_a_decomposition_carrying_noise_are_refused(tmp_path, capsys):
    """Its two recordings of a level would share the capture's noise (one image at and above
    the capture level): refused, naming the file and the key, nothing written."""
    relit = write_synthetic_decomposition(tmp_path / "relit.parquet", frames=3, height=72,
                                          width=96, noise_free=False)
    out = tmp_path / "s.npz"
    assert main(["scores", "--out", str(out), "--decomposition", str(relit), "--params",
                 json.dumps(PARAMS), "--no-progress"]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "relit.parquet" in err and "clid.denoise.enabled" in err


def test_chunked_cache_equals_unchunked(run):
    d, relit = run
    paths = [d / f"chunk{i}.npz" for i in (2, 0, 1)]  # any order
    assert main(["scores-merge", "--inputs", *map(str, paths), "--out", str(d / "merged.npz"),
                 "--decomposition", str(relit)]) == 0
    full, merged = load_cache(d / "full.npz", 7), load_cache(d / "merged.npz", 7)
    assert full.D.shape == (7, 3) and full.M.shape == (6, 3, 3)
    assert np.array_equal(full.D, merged.D) and np.array_equal(full.M, merged.M)
    assert merged.meta["scorer"]["name"] == "stability" and merged.meta["matcher"]["name"] == "orb"
    assert merged.meta["chunk"]["merged_from"] == 3
    assert np.all(full.D >= 0) and np.all(full.D <= 1)
    assert full.D[:, 0].mean() > full.D[:, 2].mean()  # light off is worse on this wall
    assert full.M[:, 2, 2].min() > 0.05 and full.M[:, 0, :].max() == 0.0


def test_each_image_is_encoded_once(run):
    d, _ = run
    stats = read_scores(d / "full.npz").meta["stats"]
    assert stats["extractions"] == 7 * 3  # T·K, not 2·(T−1)·K²
    assert stats["naive_extractions"] == 2 * 6 * 9
    merged = merge_chunks([read_scores(d / f"chunk{i}.npz") for i in range(3)], ["a", "b", "c"])
    assert merged.meta["stats"]["extractions"] == (7 + 2) * 3  # boundary frames twice


def test_merge_refuses_gaps_duplicates_and_mixed_inputs(run, tmp_path):
    d, _ = run
    chunks = [read_scores(d / f"chunk{i}.npz") for i in range(3)]
    with pytest.raises(InputError, match="indices 0..1"):
        merge_chunks(chunks[:2], ["a", "b"])
    with pytest.raises(InputError, match="chunk"):
        merge_chunks([chunks[0], chunks[0], chunks[2]], ["a", "b", "c"])
    other = ScoreChunk(chunks[1].D, chunks[1].M, chunks[1].levels, chunks[1].start,
                       chunks[1].stop, {**chunks[1].meta, "seed": 99})
    with pytest.raises(InputError, match="'seed' differs"):
        merge_chunks([chunks[0], other, chunks[2]], ["a", "b", "c"])
    shifted = ScoreChunk(chunks[1].D + 0.01, chunks[1].M, chunks[1].levels, chunks[1].start,
                         chunks[1].stop, chunks[1].meta)
    with pytest.raises(InputError, match="shared frame"):
        merge_chunks([chunks[0], shifted, chunks[2]], ["a", "b", "c"])
    with pytest.raises(InputError, match="a chunk, not a merged cache"):
        load_cache(d / "chunk1.npz")


def _broken(tmp_path, run, **changes):
    d, _ = run
    good = read_scores(d / "full.npz")
    fields = {"D": good.D, "M": good.M, "levels": good.levels, "start": 0, "stop": 7,
              "meta": good.meta, **changes}
    path = tmp_path / "broken.npz"
    write_scores(path, ScoreChunk(**fields))
    return path


def test_bad_caches_are_refused_before_use(tmp_path, run):
    d, _ = run
    good = read_scores(d / "full.npz")
    nan_d = good.D.copy()
    nan_d[2, 1] = np.nan
    with pytest.raises(InputError, match="D holds 1 non-finite"):
        read_scores(_broken(tmp_path, run, D=nan_d))
    with pytest.raises(InputError, match="M has shape"):
        read_scores(_broken(tmp_path, run, M=good.M[:-1]))
    with pytest.raises(InputError, match="outside"):
        read_scores(_broken(tmp_path, run, M=good.M + 2))
    with pytest.raises(InputError, match="holds 7 frames, the sequence has 8"):
        load_cache(d / "full.npz", n_frames=8)
    with pytest.raises(InputError, match="levels"):
        load_cache(d / "full.npz", levels=np.array([0.0, 0.4, 1.0]))
    with pytest.raises(InputError, match="different decomposition"):
        load_cache(d / "full.npz", input_sha256="0" * 64)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes((d / "full.npz").read_bytes()[:200])
    with pytest.raises(InputError, match="readable"):
        read_scores(truncated)
    np.savez(tmp_path / "other.npz", D=good.D)
    with pytest.raises(InputError, match="lacks"):
        read_scores(tmp_path / "other.npz")


def test_scores_command_checks_params_before_writing(run, tmp_path, capsys):
    _, relit = run
    out = tmp_path / "s.npz"
    base = ["scores", "--decomposition", str(relit), "--out", str(out), "--no-progress"]
    assert main([*base, "--params", json.dumps({"levles": [0, 1]})]) == 2
    assert "scores.levles" in capsys.readouterr().err
    assert main([*base, "--params", json.dumps({"levels": [0.5, 0.2]})]) == 2
    assert main([*base, "--params", json.dumps({"matcher": {"nfeatures": -1}})]) == 2
    assert main([*base, "--chunk", "3", "--chunks", "3"]) == 2
    assert main(["scores", "--decomposition", str(tmp_path / "missing.parquet"),
                 "--out", str(out)]) == 2
    assert not out.exists()


def test_nan_in_the_decomposition_is_refused(tmp_path, capsys):
    from lightning_pipe.relight import decomposition_writer

    path = tmp_path / "nan.parquet"
    with decomposition_writer(path, 72, 96, {"light_colour": [1.0, 1.0, 1.0]}) as w:
        for t in range(3):
            ambient = np.full((72, 96, 3), 0.05, np.float32)
            if t == 2:
                ambient[5, 5, 0] = np.nan
            w.append(frame_index=t, timestamp_ns=t, ambient=ambient,
                     light=np.full((72, 96, 1), 0.5, np.float32))
    out = tmp_path / "s.npz"
    assert main(["scores", "--decomposition", str(path), "--out", str(out), "--no-progress",
                 "--params", json.dumps(PARAMS)]) == 2
    assert "frame 2: ambient holds NaN or infinite values" in capsys.readouterr().err
    assert not out.exists()


def test_single_frame_sequence(tmp_path):
    relit = write_synthetic_decomposition(tmp_path / "one.parquet", frames=1, height=72, width=96)
    out = tmp_path / "one.npz"
    assert main(["scores", "--decomposition", str(relit), "--out", str(out), "--no-progress",
                 "--params", json.dumps(PARAMS)]) == 0
    cache = load_cache(out, n_frames=1)
    assert cache.D.shape == (1, 3) and cache.M.shape == (0, 3, 3)


def test_scores_a_hair_outside_the_unit_range_are_clipped_so_the_cache_reads(tmp_path):
    """A plugged-in scorer may overshoot [0, 1] by rounding; the chunk clips it, since the
    reader refuses any value outside (a whole chunk's work was refused at read before)."""
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.scores.cache import SCORES_FORMAT, compute_chunk
    from lightning_pipe.sensor import SensorModel

    class Overshooting:
        name = "overshooting"

        def utility(self, captures):
            return np.full(len(captures), 1.0 + 5e-7)

        def encode(self, captures):
            return len(captures)

        def score(self, previous, encoded):
            return np.full((previous, encoded), -5e-7)

    path = write_synthetic_decomposition(tmp_path / "dec.parquet", frames=3)
    fake = Overshooting()
    chunk = compute_chunk(DecompositionTable(path), np.array([0.0, 1.0]), fake, fake,
                          SensorModel(), 0, 0, 3, progress=False)
    chunk.meta.update(format=SCORES_FORMAT)
    write_scores(tmp_path / "s.npz", chunk)
    read = read_scores(tmp_path / "s.npz")
    assert read.D.min() == 0.0 and read.M.max() == 0.0
