"""Binary local features (ORB) shared by the default utility scorer and the default matcher.

Descriptors are kept as ±1 float32 matrices: for n-bit descriptors the dot product of two
sign vectors is ``n - 2·hamming``, so a whole similarity (hence Hamming distance) matrix is
one BLAS product, exact in float32 — faster than OpenCV's brute-force matcher for the few
hundred features per image used here, and it gives the full matrix that
mutual-nearest-neighbour and ratio tests need.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BinaryFeatures:
    """Keypoints (N, 2) float32 x, y and their descriptors as signs (N, nbits) float32 ±1."""

    points: np.ndarray
    signs: np.ndarray

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def nbits(self) -> int:
        return int(self.signs.shape[1])

    @classmethod
    def empty(cls, nbits: int = 256) -> BinaryFeatures:
        return cls(np.zeros((0, 2), np.float32), np.zeros((0, nbits), np.float32))

    @classmethod
    def from_opencv(cls, keypoints, descriptors: np.ndarray | None) -> BinaryFeatures:
        if descriptors is None or len(keypoints) == 0:
            return cls.empty()
        points = np.array([kp.pt for kp in keypoints], dtype=np.float32).reshape(-1, 2)
        return cls(points, descriptor_signs(descriptors))


def descriptor_signs(descriptors: np.ndarray) -> np.ndarray:
    """(N, bytes) uint8 packed descriptors -> (N, 8·bytes) float32 in {-1, +1}."""
    return np.unpackbits(descriptors, axis=1).astype(np.float32) * 2.0 - 1.0


def similarity_matrix(a: BinaryFeatures, b: BinaryFeatures) -> np.ndarray:
    """(Na, Nb) ``nbits - 2·hamming`` (exact integers in float32); larger is closer."""
    return a.signs @ b.signs.T


def hamming_matrix(a: BinaryFeatures, b: BinaryFeatures) -> np.ndarray:
    """(Na, Nb) float32 Hamming distances."""
    return 0.5 * (a.nbits - similarity_matrix(a, b))


def mutual_nearest(similarity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) that are each other's most similar entry in ``similarity`` (Na, Nb)."""
    if similarity.shape[0] == 0 or similarity.shape[1] == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    forward = similarity.argmax(axis=1)
    backward = similarity.argmax(axis=0)
    rows = np.flatnonzero(backward[forward] == np.arange(similarity.shape[0]))
    return rows, forward[rows]


def second_best(similarity: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Largest similarity of each of ``rows`` other than at its best column ``cols``
    (-inf when a row has a single entry): the runner-up of a ratio test."""
    if similarity.shape[1] < 2:
        return np.full(len(rows), -np.inf, dtype=np.float32)
    others = similarity[rows]
    others[np.arange(len(rows)), cols] = -np.inf
    return others.max(axis=1)
