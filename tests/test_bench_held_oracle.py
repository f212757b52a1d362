"""bench/held_oracle.py: the block DP is the exact optimum over schedules held for H frames."""

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import held_oracle as ho  # noqa: E402

from lightning_pipe.oracle.dp import optimal_schedule, schedule_energy  # noqa: E402


def _problem(frames, levels, seed):
    rng = np.random.default_rng(seed)
    return rng.random((frames, levels)), rng.random((frames - 1, levels, levels))


@pytest.mark.parametrize(("frames", "hold"), [(7, 3), (6, 2), (5, 5), (4, 9)])
def test_held_schedule_is_the_best_held_schedule(frames, hold):
    unary, pairwise = _problem(frames, 3, frames * 10 + hold)
    blocks = ho.block_bounds(frames, hold)
    best = min(schedule_energy(np.repeat(combo, [b - a for a, b in blocks]), unary, pairwise)
               for combo in itertools.product(range(3), repeat=len(blocks)))
    idx, energy = ho.held_schedule(unary, pairwise, hold)
    assert energy == pytest.approx(best)
    assert schedule_energy(idx, unary, pairwise) == pytest.approx(energy)
    for a, b in blocks:
        assert len(set(idx[a:b].tolist())) == 1


def test_hold_one_is_the_free_oracle():
    unary, pairwise = _problem(12, 4, 1)
    idx, energy = ho.held_schedule(unary, pairwise, 1)
    free_idx, free_energy = optimal_schedule(unary, pairwise)
    assert np.array_equal(idx, free_idx) and energy == pytest.approx(free_energy)


def test_block_bounds():
    assert ho.block_bounds(7, 3) == [(0, 3), (3, 6), (6, 7)]
    with pytest.raises(ValueError):
        ho.block_bounds(5, 0)
