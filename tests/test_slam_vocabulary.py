"""ORB vocabulary: clustering primitives, tree structure, DBoW2 text format, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.frames import frame_writer
from lightning_pipe.slam.vocabulary import (
    Vocabulary,
    check_vocabulary_file,
    hamming,
    hamming_to_centres,
    majority,
    train_vocabulary,
    vocab_params,
)


def random_descriptors(n: int, seed: int = 0, clusters: int = 6) -> np.ndarray:
    """Descriptors around a few random centres (flip ~10 % of the bits)."""
    rng = np.random.default_rng(seed)
    centres = rng.integers(0, 256, (clusters, 32), dtype=np.uint8)
    bits = np.unpackbits(centres[rng.integers(0, clusters, n)], axis=1)
    flips = rng.random(bits.shape) < 0.1
    return np.packbits(bits ^ flips, axis=1)


@given(st.integers(1, 40), st.integers(1, 4), st.integers(0, 10**6))
@settings(max_examples=30, deadline=None)
def test_hamming_matches_bit_count(n, k, seed):
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    c = rng.integers(0, 256, (n, k, 32), dtype=np.uint8)
    brute = np.array([[int(np.unpackbits(a[i] ^ c[i, j]).sum()) for j in range(k)]
                      for i in range(n)])
    assert np.array_equal(hamming_to_centres(a, c), brute)
    assert np.array_equal(hamming(a, c[:, 0]), brute[:, 0])


@given(st.lists(st.integers(0, 3), min_size=1, max_size=30), st.integers(0, 10**6))
@settings(max_examples=30, deadline=None)
def test_majority_is_strict_more_than_half(labels, seed):
    rng = np.random.default_rng(seed)
    labels = np.asarray(labels)
    desc = rng.integers(0, 256, (len(labels), 32), dtype=np.uint8)
    got = majority(desc, labels, 4)
    for label in range(4):
        members = np.unpackbits(desc[labels == label], axis=1)
        expected = members.sum(axis=0) > len(members) // 2
        assert np.array_equal(np.unpackbits(got[label]).astype(bool), expected)


def test_tree_structure_and_text_format(tmp_path):
    docs = [random_descriptors(150, seed=s) for s in range(6)]
    vocab = train_vocabulary(docs, branching=4, depth=2, seed=3)
    # Breadth-first: every parent comes before its children; at most k children per node.
    assert vocab.parents[0] == -1
    assert np.all(vocab.parents[1:] < np.arange(1, vocab.num_nodes))
    assert np.all(np.diff(vocab.parents[1:]) >= 0)
    assert np.bincount(vocab.parents[1:]).max() <= 4
    assert vocab.num_words == int(vocab.is_leaf[1:].sum()) > 4
    # IDF weights: leaves only, non-negative.
    assert np.all(vocab.weights[~vocab.is_leaf] == 0)
    assert np.all(vocab.weights[vocab.is_leaf] >= 0)
    path = tmp_path / "voc.txt"
    vocab.write(path)
    text = path.read_text()
    assert text.splitlines()[0] == "4 2 0 0"
    assert not text.endswith("\n")   # DBoW2 would read a trailing newline as an extra node
    line = text.splitlines()[1].split()
    assert len(line) == 35 and line[0] == "0" and line[1] in ("0", "1")
    back = Vocabulary.read(path)
    assert np.array_equal(back.parents, vocab.parents)
    assert np.array_equal(back.descriptors, vocab.descriptors)
    assert np.allclose(back.weights, vocab.weights, rtol=1e-5)
    assert check_vocabulary_file(path) == (4, 2)


def test_transform_descends_to_nearest_child():
    docs = [random_descriptors(200, seed=s) for s in range(3)]
    vocab = train_vocabulary(docs, branching=3, depth=3, seed=0)
    query = random_descriptors(20, seed=99)
    leaves = vocab.transform(query)
    assert np.all(vocab.is_leaf[leaves])
    children = vocab._children_table()
    for q, leaf in zip(query, leaves, strict=True):
        node = 0
        while children[node, 0] >= 0:
            kids = children[node][children[node] >= 0]
            node = kids[np.argmin(hamming(np.repeat(q[None], len(kids), 0),
                                          vocab.descriptors[kids]))]
        assert node == leaf


def test_training_is_seeded():
    docs = [random_descriptors(120, seed=s) for s in range(4)]
    a = train_vocabulary(docs, 4, 3, seed=7).to_text()
    b = train_vocabulary(docs, 4, 3, seed=7).to_text()
    c = train_vocabulary(docs, 4, 3, seed=8).to_text()
    assert a == b and a != c


def test_small_nodes_get_one_child_per_descriptor():
    # 4 descriptors with k = 4: each becomes a leaf directly under the root (as in DBoW2).
    desc = np.arange(4 * 32, dtype=np.uint8).reshape(4, 32)
    vocab = train_vocabulary([desc[:3], desc[3:]], branching=4, depth=3)
    assert vocab.num_nodes == 1 + 4 and np.all(vocab.parents[1:] == 0)
    assert np.array_equal(np.sort(vocab.descriptors[1:], axis=0), desc)
    # Word 3 is in one of two frames: IDF ln 2; the others likewise.
    assert np.allclose(vocab.weights[1:], np.log(2.0))


@pytest.mark.parametrize("content, problem", [
    ("", "four integers"),
    ("10 5 0\n", "four integers"),
    ("30 5 0 0\n0 1 " + "0 " * 32 + "0", "ranges"),
    ("10 5 0 0\n0 1 1 2 3 0.5", "35 fields"),
])
def test_bad_vocabulary_files(tmp_path, content, problem):
    path = tmp_path / "v.txt"
    path.write_text(content)
    with pytest.raises(InputError, match=problem):
        check_vocabulary_file(path)
    with pytest.raises(InputError, match="does not exist"):
        check_vocabulary_file(tmp_path / "missing.txt")


def test_vocab_params_checked():
    assert vocab_params({})["branching"] == 10
    with pytest.raises(ConfigError, match="slam.vocabulary.depth"):
        vocab_params({"depth": 11})
    with pytest.raises(ConfigError, match="slam.vocabulary.bogus"):
        vocab_params({"bogus": 1})


def test_slam_vocab_command(tmp_path):
    from fixtures.slam import Corridor

    corridor = Corridor(width=96, height=72, focal=72.0)
    path = tmp_path / "frames.parquet"
    meta = {"intrinsics": corridor.intrinsics}
    with frame_writer(path, 72, 96, meta) as w:
        for i, (_, ambient, light) in enumerate(corridor.frames(6)):
            w.append(frame_index=i, timestamp_ns=i * 100_000_000, level=0.5,
                     image=np.clip(ambient + 0.5 * light, 0, 1),
                     tx=0.0, ty=0.0, tz=0.0, qx=0.0, qy=0.0, qz=0.0, qw=1.0)
    out, summary = tmp_path / "voc.txt", tmp_path / "voc.json"
    # frame_stride 1: every frame (the schema's default, 2, would take 3 of the 6)
    params = json.dumps({"branching": 4, "depth": 2, "features_per_frame": 200,
                         "frame_stride": 1})
    assert main(["slam-vocab", "--frames", str(path), "--out", str(out),
                 "--summary", str(summary), "--params", params]) == 0
    assert check_vocabulary_file(out) == (4, 2)
    stats = json.loads(summary.read_text())
    assert stats["frames"] == 6 and stats["words"] > 0
    # The tracker's ORB settings reach the vocabulary: a lower FAST threshold finds more
    # corners in the same frames (the default, 20, is the schema's slam.orb.ini_th_fast).
    low = tmp_path / "voc_low.json"
    assert main(["slam-vocab", "--frames", str(path), "--out", str(tmp_path / "voc_low.txt"),
                 "--summary", str(low), "--params", params,
                 "--orb", json.dumps({"ini_th_fast": 4, "min_th_fast": 2})]) == 0
    assert json.loads(low.read_text())["descriptors"] > stats["descriptors"]
    # Bad params and a missing input fail before anything is written.
    out2 = tmp_path / "voc2.txt"
    assert main(["slam-vocab", "--frames", str(path), "--out", str(out2),
                 "--params", params, "--orb", '{"n_level": 4}']) == 2
    assert main(["slam-vocab", "--frames", str(path), "--out", str(out2),
                 "--params", '{"depth": 0}']) == 2
    assert main(["slam-vocab", "--frames", str(tmp_path / "nope.parquet"),
                 "--out", str(out2)]) == 2
    assert not out2.exists()
