"""Exact min-sum dynamic programming on a linear chain (the paper's Oracle solver).

``E(k_1:T) = Σ_t U_t(k_t) + Σ_t V_t(k_t, k_t+1)`` with unary (T, K) and pairwise
(T−1, K, K), ``pairwise[t, l, k]`` the cost of level l at t followed by k at t+1.
Forward pass ``F_t(k) = U_t(k) + min_l [F_t−1(l) + V_t−1(l, k)]`` with back-pointers, then
backtracking: O(T·K²) time, one K-vector of state plus T×K back-pointers (int8 for K ≤ 127),
float64 accumulation whatever the input dtype (float32 inputs are never copied whole).
Ties go to the lowest level index (the cheapest light), so results are deterministic.

Two implementations of the same arithmetic, bit for bit (each candidate is
``F_t(l) + (float64(V_t(l, k)) + float64(U_t+1(k)))``, the first minimum wins):

- a compiled kernel (numba, when importable) that streams the pairwise costs once from
  the caller's array, in place: the floor of this problem is reading T·K² numbers, and a
  compiled loop reaches it, where numpy pays a Python round trip per step;
- a pure-numpy fallback that folds U into V a block of steps at a time (one float64 block
  of ``_BLOCK``·K² costs alive) and runs three small numpy calls per step.

``backend="auto"`` takes the kernel for long chains only: below ``_KERNEL_MIN_STEPS`` the
numpy path finishes in milliseconds, less than importing numba costs a fresh process.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

_BLOCK = 4096  # steps whose float64 costs are materialised at once (4096·K²·8 bytes)
_KERNEL_MIN_STEPS = 20_000  # "auto" uses the compiled kernel from this many steps on

Backend = Literal["auto", "numba", "numpy"]


def _check(unary: np.ndarray, pairwise: np.ndarray) -> tuple[int, int]:
    if unary.ndim != 2 or unary.shape[0] < 1 or unary.shape[1] < 1:
        raise ValueError(f"unary must be (T, K) with T, K >= 1, got {unary.shape}")
    t, k = unary.shape
    if pairwise.shape != (t - 1, k, k):
        raise ValueError(f"pairwise must be {(t - 1, k, k)} for unary {unary.shape}, "
                         f"got {pairwise.shape}")
    return t, k


def _chain_kernel_py(unary: Any, pairwise: Any, back: Any, path: Any) -> float:
    """Forward min-sum pass and backtracking, written for numba (also runs as Python).

    For each next level k the minimum over l is a scalar running min and argmin with
    selects instead of branches (random costs make branches unpredictable); the K chains of
    one step are independent, so the CPU overlaps them. ``l`` ascends and only a strictly
    smaller candidate replaces the best, which keeps the lowest index on ties exactly like
    ``np.argmin``. Measured against a loop over l outside k with a branch: 3× faster.
    """
    t_len, k_len = unary.shape
    prefix = np.empty(k_len, np.float64)
    new = np.empty(k_len, np.float64)
    for j in range(k_len):
        prefix[j] = np.float64(unary[0, j])
    for t in range(t_len - 1):
        for j in range(k_len):
            uj = np.float64(unary[t + 1, j])
            best = prefix[0] + (np.float64(pairwise[t, 0, j]) + uj)
            arg = 0
            for l_ in range(1, k_len):
                c = prefix[l_] + (np.float64(pairwise[t, l_, j]) + uj)
                arg = l_ if c < best else arg
                best = c if c < best else best
            new[j] = best
            back[t, j] = arg
        prefix, new = new, prefix
    current = 0
    for j in range(1, k_len):
        if prefix[j] < prefix[current]:
            current = j
    energy = prefix[current]
    path[t_len - 1] = current
    for t in range(t_len - 2, -1, -1):
        current = back[t, current]
        path[t] = current
    return energy


@functools.cache
def _compiled_kernel() -> Callable[..., float] | None:
    """The numba-compiled kernel, or None where numba is not importable (then numpy runs).

    ``cache=True`` keeps the machine code on disk, so only the first process pays the
    compile (about a second); later ones load it in milliseconds.
    """
    try:
        import numba
    except ImportError:
        return None
    try:
        return numba.njit(cache=True, nogil=True)(_chain_kernel_py)
    except RuntimeError:  # no writable cache location (read-only install): compile per process
        return numba.njit(cache=False, nogil=True)(_chain_kernel_py)


def kernel_available() -> bool:
    """Whether the compiled kernel can run here (numba importable)."""
    return _compiled_kernel() is not None


def optimal_schedule(unary: np.ndarray, pairwise: np.ndarray, *,
                     backend: Backend = "auto") -> tuple[np.ndarray, float]:
    """(indices (T,) int64, minimum energy) of the chain energy; exact.

    ``backend``: "numba" (the compiled kernel; an error if numba is missing), "numpy",
    or "auto" (the kernel for chains of ``_KERNEL_MIN_STEPS`` steps or more when numba is
    importable, else numpy). All give the same schedule and energy, bit for bit.
    """
    unary = np.asarray(unary)
    pairwise = np.asarray(pairwise)
    t_len, k = _check(unary, pairwise)
    if backend not in ("auto", "numba", "numpy"):
        raise ValueError(f"backend must be auto, numba or numpy, got {backend!r}")
    if backend == "numpy" or (backend == "auto" and t_len - 1 < _KERNEL_MIN_STEPS):
        return _optimal_schedule_numpy(unary, pairwise)
    kernel = _compiled_kernel()
    if kernel is None:
        if backend == "numba":
            raise RuntimeError("backend='numba' needs the numba package (pip install numba)")
        return _optimal_schedule_numpy(unary, pairwise)
    # The kernel reads float32/float64 in place; anything else (ints, bools) is cast once.
    if unary.dtype not in (np.float32, np.float64):
        unary = unary.astype(np.float64)
    if pairwise.dtype not in (np.float32, np.float64):
        pairwise = pairwise.astype(np.float64)
    back = np.empty((max(t_len - 1, 0), k), dtype=np.int8 if k <= 127 else np.int32)
    path = np.empty(t_len, dtype=np.int64)
    energy = kernel(unary, pairwise, back, path)
    return path, float(energy)


def _optimal_schedule_numpy(unary: np.ndarray,
                            pairwise: np.ndarray) -> tuple[np.ndarray, float]:
    """The pure-numpy solver (the fallback, and the reference the kernel is tested against)."""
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
    step = path.append
    for block_array in reversed(back_blocks):  # backtrack on Python lists, block by block
        for row in reversed(block_array.tolist()):
            current = row[current]
            step(current)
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


def cost_to_go(unary: np.ndarray, pairwise: np.ndarray) -> np.ndarray:
    """(T, K) float64: ``C_t(k)``, the least energy of frames t..T−1 given level k at t.

    The backward pass of the same chain, ``C_T−1 = U_T−1`` and
    ``C_t(k) = U_t(k) + min_m [V_t(k, m) + C_t+1(m)]``; ``min_k C_0(k)`` is the DP's
    minimum energy. It prices any decision against the oracle's continuation.
    """
    unary = np.asarray(unary)
    pairwise = np.asarray(pairwise)
    t_len, k = _check(unary, pairwise)
    out = np.empty((t_len, k), dtype=np.float64)
    out[-1] = unary[-1]
    for t in range(t_len - 2, -1, -1):
        out[t] = unary[t] + (pairwise[t].astype(np.float64) + out[t + 1][None, :]).min(axis=1)
    return out


def held_level_regret(unary: np.ndarray, pairwise: np.ndarray, start: int, previous: int,
                      hold: int, *, to_go: np.ndarray | None = None) -> np.ndarray:
    """(K,) float64 regret of each level held on frames start..start+hold−1, the light at
    ``previous`` on frame start−1, and the oracle's best continuation after the hold.

    This is the decision a held-command policy takes (choose k now, keep it ``hold``
    frames): its cost ``V_start−1(previous, k) + Σ U(k) + Σ V(k, k) + min_m [V(k, m) +
    C(m)]``, minus the least of those costs, so the best level has regret 0. The terms
    before ``start`` do not depend on k and cancel. ``to_go`` is :func:`cost_to_go`'s
    array when the caller has it (it is the same for every decision of a chain).
    """
    unary = np.asarray(unary)
    pairwise = np.asarray(pairwise)
    t_len, k = _check(unary, pairwise)
    if not 0 <= start < t_len or hold < 1 or not 0 <= previous < k:
        raise ValueError(f"need 0 <= start < {t_len}, hold >= 1, 0 <= previous < {k}; got "
                         f"start {start}, hold {hold}, previous {previous}")
    stop = min(start + hold, t_len)  # first frame after the hold
    levels = np.arange(k)
    cost = unary[start:stop].astype(np.float64).sum(axis=0)
    if stop - start > 1:
        cost += pairwise[start:stop - 1, levels, levels].astype(np.float64).sum(axis=0)
    if start > 0:
        cost += pairwise[start - 1, previous].astype(np.float64)
    if stop < t_len:
        future = cost_to_go(unary, pairwise) if to_go is None else to_go
        cost += (pairwise[stop - 1].astype(np.float64) + future[stop][None, :]).min(axis=1)
    regret: np.ndarray = cost - cost.min()
    return regret


def brute_force_held_regret(unary: np.ndarray, pairwise: np.ndarray, start: int, previous: int,
                            hold: int) -> np.ndarray:
    """:func:`held_level_regret` by enumerating every continuation (tests only)."""
    import itertools

    unary = np.asarray(unary, np.float64)
    pairwise = np.asarray(pairwise, np.float64)
    t_len, k = _check(unary, pairwise)
    stop = min(start + hold, t_len)
    cost = np.full(k, np.inf)
    for level in range(k):
        for tail in itertools.product(range(k), repeat=t_len - stop):
            x = [level] * (stop - start) + list(tail)
            e = sum(unary[start + i, x[i]] for i in range(len(x)))
            e += sum(pairwise[start + i, x[i], x[i + 1]] for i in range(len(x) - 1))
            if start > 0:
                e += pairwise[start - 1, previous, level]
            cost[level] = min(cost[level], e)
    regret: np.ndarray = cost - cost.min()
    return regret
