"""oracle/risk.py: the tracking risk is 0 where the training sweep tracks best, never rewards
a chance dip in the tracked share, falls as M rises, and enters every user of the
calibration as one matching term (λ_M·w·risk on top of the linear penalty)."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.errors import InputError
from lightning_pipe.oracle.energy import PowerModel, Weights
from lightning_pipe.oracle.risk import (
    TrackingCurve,
    bin_tracked_share,
    fit_tracking_curve,
    sweep_samples,
    tracked_per_frame,
)
from lightning_pipe.oracle.solve import EnergyCalibration, fit_calibration, solve_sequence

EDGES = [0.0, 0.01, 0.02, 0.04, 0.08]


def _fit(shares: list[float]) -> TrackingCurve:
    """A curve whose bins hold the given tracked shares (one sample at each bin's middle)."""
    mids = np.array([(lo + hi) / 2 for lo, hi in zip(EDGES[:-1], EDGES[1:], strict=True)])
    return fit_tracking_curve(mids, np.array(shares), EDGES)


def test_risk_is_zero_at_the_top_and_relative_to_the_best_share():
    curve = _fit([0.3, 0.8, 0.9, 1.0])
    np.testing.assert_allclose(curve.matching, [0.005, 0.015, 0.03, 0.06])
    assert curve.risk(np.array([0.06, 0.5])) == pytest.approx([0.0, 0.0])
    assert curve.risk(np.array([0.0]))[0] == pytest.approx(0.7)        # below the first mid: flat
    assert curve.risk(np.array([0.01]))[0] == pytest.approx(1 - 0.55)  # halfway 0.3 -> 0.8


def test_a_dip_in_the_tracked_share_is_not_a_reward():
    curve = _fit([0.3, 0.9, 0.8, 0.95])
    np.testing.assert_allclose(curve.tracked, [0.3, 0.9, 0.9, 0.95])
    assert curve.risk(np.array([0.03]))[0] == pytest.approx(1 - 0.9 / 0.95)


@given(st.lists(st.floats(0.01, 1.0), min_size=4, max_size=4),
       st.lists(st.floats(0.0, 0.1), min_size=2, max_size=2))
@settings(deadline=None)
def test_risk_never_rises_with_more_matches(shares, ms):
    curve = _fit(shares)
    lo, hi = sorted(ms)
    values = curve.risk(np.array([lo, hi]))
    assert values[1] <= values[0] + 1e-12
    assert values.min() >= 0.0 and values.max() <= 1.0


def test_no_samples_or_no_tracking_is_refused_naming_the_source():
    with pytest.raises(InputError, match="lab.*nothing to fit"):
        fit_tracking_curve(np.array([2.0]), np.array([1.0]), EDGES, "lab")
    with pytest.raises(InputError, match="lab.*never tracked.*weight: 0"):
        fit_tracking_curve(np.array([0.005, 0.05]), np.zeros(2), EDGES, "lab")


def test_every_value_falls_in_exactly_one_bin():
    edges = [0.0, 0.01, 0.02, 0.2, 1.0]
    m = np.array([0.0, 0.01, 0.010001, 0.05, 0.2, 0.2001, 1.0])
    rows = bin_tracked_share(m, np.ones_like(m), edges)
    assert sum(n for _, _, n, _ in rows) == len(m)
    by_bin = {(lo, hi): n for lo, hi, n, _ in rows}
    assert by_bin[(0.0, 0.01)] == 2 and by_bin[(0.01, 0.02)] == 1 and by_bin[(0.2, 1.0)] == 2


def test_tracked_per_frame_counts_a_missing_tail_as_lost():
    runs = [["OK", "OK", "LOST", "OK", "OK"], ["LOST", "OK"]]
    np.testing.assert_allclose(tracked_per_frame(runs, 4, 1), [0.5, 1.0, 0.0, 0.5])


def test_tracked_per_frame_counts_sustained_tracking_as_the_evaluation_does():
    """Isolated OK frames after resets are not tracking: 0.5 raw, 0 in stretches of 10."""
    flicker = ["OK", "LOST"] * 5
    steady = ["LOST"] * 3 + ["OK"] * 10
    np.testing.assert_allclose(tracked_per_frame([flicker], 10, 10), np.zeros(10))
    np.testing.assert_allclose(tracked_per_frame([steady], 13, 10), [0] * 3 + [1] * 10)
    np.testing.assert_allclose(tracked_per_frame([flicker], 10, 1).mean(), 0.5)


def test_sweep_samples_pair_each_level_s_diagonal_with_its_runs():
    levels = np.asarray([0.0, 0.3, 1.0], np.float32)  # the cache's float32 levels
    M = np.zeros((2, 3, 3))
    M[:, 1, 1], M[:, 2, 2] = 0.05, 0.2
    m, t = sweep_samples(M, levels, {0.3: [["OK", "LOST", "OK"]], 1.0: [["OK", "OK"]] * 2},
                         min_run=1)
    np.testing.assert_allclose(m, [0.05, 0.05, 0.2, 0.2])
    np.testing.assert_allclose(t, [1.0, 0.0, 1.0, 1.0])
    with pytest.raises(InputError, match="hall.*sweep level 0.5"):
        sweep_samples(M, levels, {0.5: [["OK"]]}, "hall", min_run=1)


def test_curve_round_trips_through_the_calibration_file_and_bad_ones_are_refused():
    rng = np.random.default_rng(0)
    cache = SimpleNamespace(D=rng.uniform(0.9, 1.0, (8, 4)), M=rng.uniform(0, 0.3, (7, 4, 4)))
    cal = dataclasses.replace(fit_calibration({"a": cache}), tracking=_fit([0.3, 0.8, 0.9, 1.0]),
                              risk_weight=3.0)
    back = EnergyCalibration.from_json(json.loads(json.dumps(cal.to_json())))
    assert back == cal
    old = {k: v for k, v in cal.to_json().items() if k != "tracking_risk"}
    assert EnergyCalibration.from_json(old).risk_weight == 0.0  # a file from before the term
    bad = cal.to_json()
    bad["tracking_risk"]["tracked"] = [0.9, 0.3, 0.8, 1.0]  # decreasing
    with pytest.raises(InputError, match="cal.json.*tracking curve"):
        EnergyCalibration.from_json(bad, "cal.json")
    bad = cal.to_json()
    bad["tracking_risk"]["weight"] = -1
    with pytest.raises(InputError, match="cal.json.*weight"):
        EnergyCalibration.from_json(bad, "cal.json")
    with pytest.raises(ValueError, match="needs a tracking curve"):
        dataclasses.replace(cal, tracking=None)


def test_the_risk_adds_weight_times_risk_to_the_matching_penalty_and_lights_a_knee():
    """Two levels; at the dark one M sits on the knee. The linear term alone prices the
    knee too low to pay for the light; the risk term pays for it."""
    levels = np.array([0.0, 1.0])
    t = 6
    D = np.tile([0.95, 0.93], (t, 1))   # λ_D = 0 below: D only needs a range
    M = np.empty((t - 1, 2, 2))
    M[:, 0, :], M[:, 1, :] = 0.012, 0.05    # dark: 6 matches, lit: 25
    train = SimpleNamespace(D=np.r_[D, [[0.9, 1.0]]], M=np.r_[M, np.full((1, 2, 2), 0.3)])
    linear = fit_calibration({"a": train})
    curve = _fit([0.3, 0.8, 0.97, 1.0])
    risky = dataclasses.replace(linear, tracking=curve, risk_weight=3.0)
    _, m_lin = linear.penalties(D, M)
    _, m_risk = risky.penalties(D, M)
    np.testing.assert_allclose(m_lin - m_risk, 3.0 * curve.risk(M))
    weights = Weights(lambda_D=0.0, lambda_P=0.3, lambda_M=1.0, lambda_S=0.0)
    dark = solve_sequence(D, M, levels, weights, PowerModel(), linear, "a")
    lit = solve_sequence(D, M, levels, weights, PowerModel(), risky, "a")
    assert dark.indices.tolist() == [0] * t
    # lit wherever a pair follows (the last frame has no next frame to match: dark)
    assert lit.indices.tolist() == [1] * (t - 1) + [0]
    same = solve_sequence(D, M, levels, weights, PowerModel(),
                          dataclasses.replace(risky, risk_weight=0.0), "a")
    assert np.array_equal(same.indices, dark.indices) and same.energy == dark.energy
