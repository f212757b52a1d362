"""Calibrated energy terms and the one solve core shared by the oracle stage and tuning."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lightning_pipe.errors import InputError
from lightning_pipe.oracle.dp import optimal_schedule
from lightning_pipe.oracle.energy import PowerModel, Weights, energy_terms
from lightning_pipe.oracle.solve import (
    EnergyCalibration,
    fit_calibration,
    solve_sequence,
    term_swings,
)

LEVELS = np.linspace(0, 1, 4)


def _cache(rng, t=12, k=4, d_lo=0.9, d_hi=1.0, m_hi=0.3):
    return SimpleNamespace(D=rng.uniform(d_lo, d_hi, (t, k)),
                           M=rng.uniform(0.0, m_hi, (t - 1, k, k)))


@given(arrays(np.float64, (6, 4), elements=st.floats(0, 1)),
       arrays(np.float64, (5, 4, 4), elements=st.floats(0, 1)))
@settings(max_examples=40, deadline=None)
def test_penalties_are_in_unit_range_and_keep_the_order_of_levels(D, M):
    cal = fit_calibration({"a": SimpleNamespace(D=np.r_[D, [[0.0] * 4, [1.0] * 4]],
                                                M=np.r_[M, np.zeros((1, 4, 4)), np.ones((1, 4, 4))])})
    d, m = cal.penalties(D, M)
    assert d.min() >= 0 and d.max() <= 1 and m.min() >= 0 and m.max() <= 1
    # a linear, clipped map: a level with a larger raw penalty never gets a smaller one
    order = np.argsort(D, axis=1, kind="stable")
    assert np.all(np.diff(np.take_along_axis(d, order, axis=1), axis=1) >= -1e-12)


def test_calibration_gives_raw_terms_the_range_of_power():
    """Raw D in [0.9, 1] and M in [0, 0.3] swing far less than power; calibrated, they don't."""
    rng = np.random.default_rng(0)
    train = {"a": _cache(rng), "b": _cache(rng)}
    cal = fit_calibration(train, (5, 95))
    power = PowerModel()
    raw = term_swings(train["a"].D, train["a"].M, LEVELS, power)
    d, m = cal.penalties(train["a"].D, train["a"].M)
    scaled = term_swings(d, m, LEVELS, power)
    assert raw["D"] < 0.15 * raw["P"]
    assert scaled["D"] > 0.5 * scaled["P"] and scaled["M"] > 0.5 * scaled["P"]
    back = EnergyCalibration.from_json(cal.to_json())
    assert back == cal


def test_degenerate_training_terms_name_the_sequences():
    rng = np.random.default_rng(1)
    dead = SimpleNamespace(D=rng.uniform(0.9, 1.0, (5, 4)), M=np.zeros((4, 4, 4)))
    with pytest.raises(InputError, match="matching has a degenerate range") as info:
        fit_calibration({"lab": dead, "hall": dead})
    assert "lab, hall" in str(info.value)
    with pytest.raises(InputError):
        fit_calibration({})


def test_solve_equals_dp_on_calibrated_terms():
    rng = np.random.default_rng(2)
    cache = _cache(rng)
    cal = fit_calibration({"a": cache})
    w = Weights(2.0, 0.5, 1.0, 0.1)
    sol = solve_sequence(cache.D, cache.M, LEVELS, w, PowerModel(), cal, "a")
    d, m = cal.penalties(cache.D, cache.M)
    indices, energy = optimal_schedule(*energy_terms(d, m, LEVELS, w, PowerModel()))
    assert np.array_equal(sol.indices, indices) and sol.energy == pytest.approx(energy)
    terms = sol.terms(LEVELS, PowerModel())
    assert np.allclose(terms["D"], d[np.arange(len(indices)), indices])
