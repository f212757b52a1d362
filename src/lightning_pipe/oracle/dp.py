"""Exact min-sum dynamic programming on a linear chain (the paper's Oracle solver).

``E(k_1:T) = Σ_t U_t(k_t) + Σ_t V_t(k_t, k_t+1)`` with unary (T, K) and pairwise
(T−1, K, K), ``pairwise[t, l, k]`` the cost of level l at t followed by k at t+1.
Forward pass ``F_t(k) = U_t(k) + min_l [F_t−1(l) + V_t−1(l, k)]`` with back-pointers, then
backtracking: O(T·K²) time, one K-vector of state plus T×K back-pointers (int8 for K ≤ 127),
float64 accumulation whatever the input dtype (float32 inputs are never copied whole).
Ties go to the lowest level index (the cheapest light), so results are deterministic.
"""

from __future__ import annotations

import numpy as np

_BLOCK = 4096  # steps whose float64 costs are materialised at once (4096·K²·8 bytes)


def _check(unary: np.ndarray, pairwise: np.ndarray) -> tuple[int, int]:
    if unary.ndim != 2 or unary.shape[0] < 1 or unary.shape[1] < 1:
        raise ValueError(f"unary must be (T, K) with T, K >= 1, got {unary.shape}")
    t, k = unary.shape
    if pairwise.shape != (t - 1, k, k):
        raise ValueError(f"pairwise must be {(t - 1, k, k)} for unary {unary.shape}, "
                         f"got {pairwise.shape}")
    return t, k


def optimal_schedule(unary: np.ndarray, pairwise: np.ndarray) -> tuple[np.ndarray, float]:
    """(indices (T,) int64, minimum energy) of the chain energy; exact."""
    unary = np.asarray(unary)
    pairwise = np.asarray(pairwise)
    t_len, k = _check(unary, pairwise)
    columns = np.arange(k)
    prefix = unary[0].astype(np.float64)
    back_blocks = []
    # Fold U_t+1 into V_t for a block of steps at once (vectorised, float64, laid out as
    # [t, k, l] so the previous prefix broadcasts without a view), so the hot loop is three
    # small numpy calls per step: at K = 11 Python overhead, not flops, sets the pace.
    for lo in range(0, t_len - 1, _BLOCK):
        hi = min(lo + _BLOCK, t_len - 1)
        step_cost = (pairwise[lo:hi].astype(np.float64)
                     + unary[lo + 1:hi + 1, None, :]).transpose(0, 2, 1).copy()
        block: list[np.ndarray] = []
        keep = block.append
        for cost in step_cost:
            candidates = prefix + cost  # [k, l] = F_t(l) + V_t(l, k) + U_t+1(k)
            best = candidates.argmin(axis=1)
            keep(best)
            prefix = candidates[columns, best]
        back_blocks.append(np.array(block, dtype=np.int8 if k <= 127 else np.int32))
    current = int(prefix.argmin())
    energy = float(prefix[current])
    path = [current]
    keep_index = path.append
    for block_array in reversed(back_blocks):  # backtrack on Python lists, block by block
        for row in reversed(block_array.tolist()):
            current = row[current]
            keep_index(current)
    return np.array(path[::-1], dtype=np.int64), energy


def schedule_energy(indices: np.ndarray, unary: np.ndarray, pairwise: np.ndarray) -> float:
    """Energy of one schedule under the same unary and pairwise terms (float64)."""
    unary = np.asarray(unary)
    pairwise = np.asarray(pairwise)
    t_len, k = _check(unary, pairwise)
    idx = np.asarray(indices, dtype=np.int64)
    if idx.shape != (t_len,) or idx.min() < 0 or idx.max() >= k:
        raise ValueError(f"indices must be (T,) = ({t_len},) in 0..{k - 1}")
    total = unary[np.arange(t_len), idx].astype(np.float64).sum()
    if t_len > 1:
        total += pairwise[np.arange(t_len - 1), idx[:-1], idx[1:]].astype(np.float64).sum()
    return float(total)


def brute_force_schedule(unary: np.ndarray, pairwise: np.ndarray) -> tuple[np.ndarray, float]:
    """Enumerate all K^T schedules (tests only: tiny T, K)."""
    import itertools

    t_len, k = _check(np.asarray(unary), np.asarray(pairwise))
    best, best_energy = None, np.inf
    for combo in itertools.product(range(k), repeat=t_len):
        e = schedule_energy(np.array(combo), unary, pairwise)
        if e < best_energy:
            best, best_energy = np.array(combo), e
    assert best is not None  # every schedule has a finite energy
    return best, float(best_energy)
