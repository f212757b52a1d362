"""A DBoW2 ORB vocabulary trained from the project's own frames.

ORB-SLAM3 cannot run without a bag-of-words vocabulary, and the official ``ORBvoc.txt`` is a
download (not allowed at run time). A vocabulary is a tree of binary ORB descriptors built
by hierarchical k-majority clustering (k-means with Hamming distance and the bitwise
majority as the mean), with IDF weights on the leaves (the words). It is written in the text
format DBoW2's ``loadFromTextFile`` reads: a header line ``k L scoring weighting`` and one
line per node in breadth-first order, ``parent_id is_leaf d0 ... d31 weight``; the root
(node 0) has no line, and the file must not end with a newline (the reader would add an
empty node).

The clustering runs one tree level at a time for all nodes of that level together (Hamming
distances by ``np.bitwise_count`` on XORed packed bytes, majorities by segment sums of
unpacked bits), so its cost is a few numpy passes per level instead of a Python loop per
node.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError
from lightning_pipe.params import defaults

log = logging.getLogger(__name__)

DESCRIPTOR_BYTES = 32
SCORING_L1 = 0      # DBoW2 ScoringType L1_NORM (what ORB-SLAM3's ORBvoc.txt uses)
WEIGHTING_TF_IDF = 0  # DBoW2 WeightingType TF_IDF
_CHUNK_ROWS = 1 << 16


def hamming_to_centres(descriptors: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(N, 32) uint8 against per-row centres (N, k, 32) -> (N, k) int Hamming distances."""
    out = np.empty(centres.shape[:2], dtype=np.int32)
    for lo in range(0, len(descriptors), _CHUNK_ROWS):
        hi = lo + _CHUNK_ROWS
        xor = np.bitwise_xor(descriptors[lo:hi, None, :], centres[lo:hi])
        out[lo:hi] = np.bitwise_count(xor).sum(axis=-1, dtype=np.int32)
    return out


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamming distance of two (N, 32) uint8 arrays -> (N,)."""
    return np.bitwise_count(np.bitwise_xor(a, b)).sum(axis=-1, dtype=np.int32)


def majority(descriptors: np.ndarray, labels: np.ndarray, n_labels: int) -> np.ndarray:
    """Bitwise majority of the descriptors of each label -> packed (n_labels, 32) uint8.

    A bit is set when more than ``count // 2`` members have it (DBoW2's ``FORB::meanValue``).
    Bit counts come from a sparse one-hot (labels x rows) product with the unpacked bits,
    a chunk of rows at a time (numpy's segment reductions are an order of magnitude slower).
    """
    import scipy.sparse as sparse

    sums = np.zeros((n_labels, 8 * DESCRIPTOR_BYTES), dtype=np.float64)
    for lo in range(0, len(descriptors), _CHUNK_ROWS):
        hi = min(lo + _CHUNK_ROWS, len(descriptors))
        onehot = sparse.csr_matrix((np.ones(hi - lo, np.float32), (labels[lo:hi],
                                    np.arange(hi - lo))), shape=(n_labels, hi - lo))
        sums += onehot @ np.unpackbits(descriptors[lo:hi], axis=1).astype(np.float32)
    counts = np.bincount(labels, minlength=n_labels)
    return np.packbits(sums > (counts[:, None] // 2), axis=1)


@dataclass
class Vocabulary:
    """A vocabulary tree in breadth-first order; node 0 is the root."""

    branching: int
    depth: int
    parents: np.ndarray       # (M,) int64, parents[0] = -1
    descriptors: np.ndarray   # (M, 32) uint8 (root: zeros)
    weights: np.ndarray       # (M,) float64, IDF on leaves, 0 elsewhere

    @property
    def num_nodes(self) -> int:
        return len(self.parents)

    @property
    def is_leaf(self) -> np.ndarray:
        has_child = np.zeros(self.num_nodes, dtype=bool)
        has_child[self.parents[1:]] = True
        return ~has_child

    @property
    def num_words(self) -> int:
        return int(self.is_leaf[1:].sum())

    def _children_table(self) -> np.ndarray:
        """(M, k) child ids per node, -1 padded (children of a node are consecutive ids)."""
        table = np.full((self.num_nodes, self.branching), -1, dtype=np.int64)
        kids = np.arange(1, self.num_nodes)
        parent_of = self.parents[1:]
        if np.any(np.diff(parent_of) < 0):
            raise ValueError("vocabulary nodes are not in breadth-first order")
        _, first = np.unique(parent_of, return_index=True)
        rank = np.arange(len(kids)) - np.repeat(first, np.diff(np.append(first, len(kids))))
        if len(rank) and rank.max() >= self.branching:
            raise ValueError("a node has more children than the branching factor")
        table[parent_of, rank] = kids
        return table

    def transform(self, descriptors: np.ndarray) -> np.ndarray:
        """Leaf node id of each descriptor by greedy descent (what DBoW2 ``transform`` does)."""
        descriptors = np.ascontiguousarray(descriptors, dtype=np.uint8)
        children = self._children_table()
        node = np.zeros(len(descriptors), dtype=np.int64)
        for _ in range(self.depth):
            kids = children[node]                                  # (N, k)
            active = kids[:, 0] >= 0
            if not active.any():
                break
            cand = kids[active]
            dist = hamming_to_centres(descriptors[active], self.descriptors[np.maximum(cand, 0)])
            dist = np.where(cand >= 0, dist, np.iinfo(np.int32).max)
            node[active] = cand[np.arange(len(cand)), np.argmin(dist, axis=1)]
        return node

    def set_idf_weights(self, documents: Sequence[np.ndarray]) -> None:
        """IDF weight ln(N / N_i) per word, N_i = documents (frames) that contain word i."""
        sizes = [len(d) for d in documents]
        words = self.transform(np.concatenate(documents)) if sum(sizes) else np.empty(0, int)
        doc_of = np.repeat(np.arange(len(documents)), sizes)
        pairs = np.unique(doc_of * self.num_nodes + words)
        containing = np.bincount(pairs % self.num_nodes, minlength=self.num_nodes)
        weights = np.zeros(self.num_nodes, dtype=np.float64)
        seen = self.is_leaf & (containing > 0)
        seen[0] = False
        weights[seen] = np.log(len(documents) / containing[seen])
        self.weights = weights

    def to_text(self) -> str:
        """The DBoW2 text format (no trailing newline)."""
        leaf = self.is_leaf.astype(int)
        lines = [f"{self.branching} {self.depth} {SCORING_L1} {WEIGHTING_TF_IDF}"]
        for node in range(1, self.num_nodes):
            desc = " ".join(str(int(b)) for b in self.descriptors[node])
            lines.append(f"{int(self.parents[node])} {leaf[node]} {desc} "
                         f"{self.weights[node]:.6g}")
        return "\n".join(lines)

    def write(self, path: str | Path) -> None:
        with atomic_path(path) as tmp:
            tmp.write_text(self.to_text())

    @classmethod
    def read(cls, path: str | Path) -> Vocabulary:
        """Parse a text vocabulary (small ones: tests and checks; ORBvoc.txt takes a while)."""
        path = Path(path)
        k, depth = check_vocabulary_file(path)
        parents, descs, weights = [-1], [np.zeros(DESCRIPTOR_BYTES, np.uint8)], [0.0]
        with path.open() as f:
            next(f)
            for number, line in enumerate(f, start=2):
                parts = line.split()
                if not parts:
                    raise InputError(path, f"line {number}: empty node line")
                if len(parts) != DESCRIPTOR_BYTES + 3:
                    raise InputError(path, f"line {number}: expected {DESCRIPTOR_BYTES + 3} "
                                           f"fields, found {len(parts)}")
                parent = int(parts[0])
                if not 0 <= parent < len(parents):
                    raise InputError(path, f"line {number}: parent {parent} not defined yet")
                parents.append(parent)
                descs.append(np.array([int(p) for p in parts[2:-1]], dtype=np.uint8))
                weights.append(float(parts[-1]))
        return cls(k, depth, np.array(parents, dtype=np.int64), np.stack(descs),
                   np.array(weights, dtype=np.float64))


def check_vocabulary_file(path: str | Path) -> tuple[int, int]:
    """Check a vocabulary's header and first node line as ORB-SLAM3 would; return (k, L).

    ORB-SLAM3 prints and carries on (or crashes) on a bad file; checking here turns that
    into an InputError before a SLAM run starts. Reads only the first two lines.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "vocabulary file does not exist")
    with path.open("rb") as f:
        head = f.readline().decode(errors="replace").split()
        first = f.readline().decode(errors="replace").split()
    try:
        k, depth, scoring, weighting = (int(v) for v in head)
    except ValueError as exc:
        raise InputError(path, "first line must be 'k L scoring weighting' (four integers); "
                               "is this a DBoW2 text vocabulary?") from exc
    if not (0 <= k <= 20 and 1 <= depth <= 10 and 0 <= scoring <= 5 and 0 <= weighting <= 3):
        raise InputError(path, f"header '{' '.join(head)}' out of DBoW2's ranges "
                               "(k <= 20, 1 <= L <= 10, scoring <= 5, weighting <= 3)")
    if len(first) != DESCRIPTOR_BYTES + 3:
        raise InputError(path, f"node lines need {DESCRIPTOR_BYTES + 3} fields "
                               f"(parent is_leaf d0..d31 weight), found {len(first)}")
    return k, depth


def _kmeanspp_seeds(desc: np.ndarray, group_of: np.ndarray, starts: np.ndarray,
                    counts: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeds for every group at once -> centres (G, k, 32).

    ``desc`` is sorted by group; sampling is proportional to the Hamming distance to the
    nearest seed so far (DBoW2's choice for binary descriptors).
    """
    n_groups = len(starts)
    centres = np.empty((n_groups, k, DESCRIPTOR_BYTES), dtype=np.uint8)
    first = starts + np.floor(rng.random(n_groups) * counts).astype(np.int64)
    centres[:, 0] = desc[first]
    min_dist = hamming(desc, centres[group_of, 0]).astype(np.float64)
    for j in range(1, k):
        cum = np.cumsum(min_dist)
        before = np.where(starts > 0, cum[starts - 1], 0.0)
        total = cum[starts + counts - 1] - before
        target = before + rng.random(n_groups) * total
        pick = np.searchsorted(cum, target, side="right")
        # Groups whose members all coincide with a seed (total 0) reuse their first member.
        pick = np.where(total > 0, np.minimum(pick, starts + counts - 1), starts)
        centres[:, j] = desc[pick]
        min_dist = np.minimum(min_dist, hamming(desc, centres[group_of, j]))
    return centres


def train_vocabulary(documents: Sequence[np.ndarray], branching: int = 10, depth: int = 5,
                     iterations: int = 10, seed: int = 0) -> Vocabulary:
    """Hierarchical k-majority clustering of the descriptors of ``documents`` (one per frame).

    A node with at most ``branching`` descriptors gets one child per descriptor and a child
    with a single descriptor is a leaf, as in DBoW2; empty clusters are dropped.
    """
    if not 2 <= branching <= 20 or not 1 <= depth <= 10:
        raise ValueError("need 2 <= branching <= 20 and 1 <= depth <= 10 (DBoW2 limits)")
    nonempty = [np.asarray(d, dtype=np.uint8).reshape(-1, DESCRIPTOR_BYTES) for d in documents]
    desc = np.concatenate(nonempty) if nonempty else np.empty((0, DESCRIPTOR_BYTES), np.uint8)
    if len(desc) < branching:
        raise ValueError(f"only {len(desc)} descriptors: too few to train a vocabulary")
    rng = np.random.default_rng(seed)
    parents: list[np.ndarray] = [np.array([-1])]
    node_desc: list[np.ndarray] = [np.zeros((1, DESCRIPTOR_BYTES), np.uint8)]
    n_nodes = 1
    assign = np.zeros(len(desc), dtype=np.int64)   # node each descriptor sits in
    for level in range(1, depth + 1):
        order = np.argsort(assign, kind="stable")
        node_ids, starts, counts = np.unique(assign[order], return_index=True,
                                             return_counts=True)
        group_index = np.repeat(np.arange(len(node_ids)), counts)   # per sorted descriptor
        position = np.arange(len(order)) - np.repeat(starts, counts)
        n_children = np.where((counts > 1) & (counts <= branching), counts, 0)
        big = counts > branching
        child_of = np.full(len(desc), -1, dtype=np.int64)            # new node per descriptor
        if big.any():
            # k-majority clustering of all big groups together.
            in_big = big[group_index]
            members = order[in_big]
            g_counts = counts[big]
            g_starts = np.concatenate([[0], np.cumsum(g_counts)[:-1]])
            group_of = np.repeat(np.arange(len(g_counts)), g_counts)
            d_big = desc[members]
            centres = _kmeanspp_seeds(d_big, group_of, g_starts, g_counts, branching, rng)
            labels = np.full(len(members), -1, dtype=np.int64)
            for _ in range(max(1, iterations)):
                new_labels = np.argmin(hamming_to_centres(d_big, centres[group_of]), axis=1)
                if np.array_equal(new_labels, labels):
                    break
                labels = new_labels
                key = group_of * branching + labels
                means = majority(d_big, key, len(g_counts) * branching)
                filled = np.bincount(key, minlength=len(means)) > 0
                # Empty clusters keep their seed (and are dropped below).
                centres.reshape(-1, DESCRIPTOR_BYTES)[filled] = means[filled]
            occupied = np.zeros((len(g_counts), branching), dtype=bool)
            occupied[group_of, labels] = True      # empty clusters are dropped
            n_children[big] = occupied.sum(axis=1)
        # Children are numbered in parent order, which keeps the file breadth-first.
        base = n_nodes + np.concatenate([[0], np.cumsum(n_children)[:-1]])
        total = int(n_children.sum())
        if total == 0:
            break
        level_desc = np.empty((total, DESCRIPTOR_BYTES), dtype=np.uint8)
        small_sorted = ((counts > 1) & (counts <= branching))[group_index]
        small_ids = base[group_index[small_sorted]] + position[small_sorted]
        child_of[order[small_sorted]] = small_ids
        level_desc[small_ids - n_nodes] = desc[order[small_sorted]]
        if big.any():
            slot_rank = np.cumsum(occupied, axis=1) - 1
            slot_ids = base[big][:, None] + slot_rank                # valid where occupied
            child_of[members] = slot_ids[group_of, labels]
            level_desc[slot_ids[occupied] - n_nodes] = centres[occupied]
        parents.append(np.repeat(node_ids, n_children))
        node_desc.append(level_desc)
        n_nodes += total
        log.info("vocabulary level %d: %d nodes so far", level, n_nodes)
        # Descriptors that ended alone in a node (a leaf) are not clustered further.
        keep = child_of >= 0
        desc, assign = desc[keep], child_of[keep]
        if len(desc) == 0:
            break
    vocab = Vocabulary(branching, depth, np.concatenate(parents).astype(np.int64),
                       np.concatenate(node_desc), np.zeros(n_nodes))
    vocab.set_idf_weights(nonempty)
    return vocab


def orb_descriptors(gray8: np.ndarray, n_features: int = 1000, scale_factor: float = 1.2,
                    n_levels: int = 8, fast_threshold: int = 20) -> np.ndarray:
    """ORB descriptors of one 8-bit image with ORB-SLAM3's extractor settings -> (n, 32)."""
    import cv2

    orb = cv2.ORB_create(nfeatures=n_features, scaleFactor=scale_factor, nlevels=n_levels,
                         edgeThreshold=19, patchSize=31, fastThreshold=fast_threshold)
    _, desc = orb.detectAndCompute(np.ascontiguousarray(gray8), None)
    return np.empty((0, DESCRIPTOR_BYTES), np.uint8) if desc is None else desc


def descriptors_of_frames(images: Iterable[np.ndarray], **orb_params) -> list[np.ndarray]:
    """One descriptor array per 8-bit image (each frame is one IDF document)."""
    return [orb_descriptors(img, **orb_params) for img in images]


# The schema's ``slam.vocabulary`` block holds the defaults (frame_stride 2, as the workflow
# passes it; this module once said 1 for a command run by hand).
VOCAB_DEFAULTS: dict = dict(defaults("slam.vocabulary"))


def vocab_params(raw: dict | None, prefix: str = "slam.vocabulary.") -> dict:
    """Vocabulary training params over the defaults, each checked (ConfigError by key)."""
    from lightning_pipe.errors import ConfigError

    params = dict(VOCAB_DEFAULTS)
    for key, value in (raw or {}).items():
        if key not in VOCAB_DEFAULTS:
            raise ConfigError(f"{prefix}{key}", f"unknown key (known: {', '.join(VOCAB_DEFAULTS)})")
        params[key] = value
    limits = {"branching": (2, 20), "depth": (1, 10), "iterations": (1, 1000),
              "seed": (0, 2**31 - 1), "features_per_frame": (50, 20000),
              "frame_stride": (1, 100000), "max_frames": (1, 10**7)}
    for key, (lo, hi) in limits.items():
        value = params[key]
        if key == "max_frames" and value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise ConfigError(f"{prefix}{key}", f"must be an integer in [{lo}, {hi}], got {value!r}")
    return params
