"""oracle/trust.py: a level whose relit frames track where the real recording does not is
left out, with every level beyond it away from the capture; the priced-out levels are never
chosen, and the DP over the rest is exactly the DP over the trusted levels alone."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.errors import InputError
from lightning_pipe.oracle.dp import optimal_schedule
from lightning_pipe.oracle.energy import PowerModel, Weights, schedule_energy_from_scores
from lightning_pipe.oracle.solve import EnergyCalibration, fit_calibration, solve_sequence
from lightning_pipe.oracle.trust import (
    TrustCheck,
    exclude_levels,
    exclusion_cost,
    level_mask,
    optimistic_share,
    untrusted_levels,
)

LEVELS = [0.0, 0.1, 0.2, 0.5, 0.8, 1.0]


def test_a_frame_is_optimistic_only_when_relit_tracks_and_the_recording_loses():
    relit = np.array([1.0, 0.6, 0.6, 0.4, 1.0, 0.0])
    recorded = np.array([0.0, 0.2, 0.4, 0.0, 1.0, 1.0])
    # frames 0 and 1 count; 2: the recording tracks too often; 3: relit too rarely
    assert optimistic_share(relit, recorded, 0.6, 0.2) == pytest.approx(2 / 6)
    with pytest.raises(ValueError, match="same frames"):
        optimistic_share(relit, recorded[:-1], 0.6, 0.2)


def test_a_failing_reference_takes_every_level_beyond_it_away_from_the_capture():
    def check(level, share):
        return TrustCheck("s", level, share, 100)

    assert untrusted_levels(LEVELS, 0.5, [check(0.0, 0.2), check(1.0, 0.0)], 0.05) == (0.0,)
    assert untrusted_levels(LEVELS, 0.5, [check(0.1, 0.2)], 0.05) == (0.0, 0.1)
    assert untrusted_levels(LEVELS, 0.5, [check(0.8, 0.3)], 0.05) == (0.8, 1.0)
    assert untrusted_levels(LEVELS, 0.5, [check(0.0, 0.05)], 0.05) == ()  # at tolerance: kept
    assert untrusted_levels(LEVELS, 0.5, [check(0.5, 1.0)], 0.05) == ()   # the capture itself
    # one failing sequence is enough
    assert untrusted_levels(LEVELS, 0.5, [check(0.0, 0.0),
                                          TrustCheck("t", 0.0, 0.3, 50)], 0.05) == (0.0,)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 12), st.integers(2, 6), st.integers(0, 2**31 - 1),
       st.lists(st.booleans(), min_size=6, max_size=6))
def test_pricing_levels_out_is_the_dp_over_the_others(t, k, seed, excluded):
    rng = np.random.default_rng(seed)
    unary = rng.uniform(0, 3, (t, k))
    pairwise = rng.uniform(0, 2, (t - 1, k, k))
    mask = np.array(excluded[:k])
    if mask.all():
        mask[rng.integers(k)] = False
    path, _ = optimal_schedule(exclude_levels(unary, pairwise, mask), pairwise)
    allowed = np.flatnonzero(~mask)
    sub, sub_energy = optimal_schedule(unary[:, allowed],
                                       pairwise[:, allowed][:, :, allowed])
    assert not mask[path].any()
    energy = unary[np.arange(t), path].sum() + pairwise[np.arange(t - 1), path[:-1], path[1:]].sum()
    assert energy == pytest.approx(sub_energy)
    assert np.array_equal(path, allowed[sub])  # ties go to the lowest index in both


def test_exclusion_needs_one_level_left_and_a_matching_mask():
    unary, pairwise = np.zeros((3, 2)), np.zeros((2, 2, 2))
    with pytest.raises(ValueError, match="every level is excluded"):
        exclude_levels(unary, pairwise, np.array([True, True]))
    with pytest.raises(ValueError, match="does not match"):
        exclude_levels(unary, pairwise, np.array([True]))
    assert exclusion_cost(unary, pairwise) == 1.0
    assert level_mask(np.array(LEVELS), (0.0, 1.0)).tolist() == [True] + [False] * 4 + [True]


def _calibration(untrusted):
    rng = np.random.default_rng(1)
    cache = SimpleNamespace(D=rng.uniform(0.9, 1.0, (9, len(LEVELS))),
                            M=rng.uniform(0, 0.3, (8, len(LEVELS), len(LEVELS))))
    cal = dataclasses.replace(fit_calibration({"a": cache}), untrusted=untrusted,
                              trust_checks=(TrustCheck("a", 0.0, 0.22, 9),),
                              trust_tolerance=0.05)
    return cal, cache


def test_the_oracle_and_the_scored_energy_see_the_same_constraint():
    """Power dear enough to want the light off: with 0 % untrusted the oracle takes 10 %,
    and any schedule's energy is scored with the same priced-out levels."""
    cal, cache = _calibration((0.0,))
    weights = Weights(lambda_D=0.1, lambda_P=20.0, lambda_M=1.0, lambda_S=0.0)
    lv = np.array(LEVELS)
    sol = solve_sequence(cache.D, cache.M, lv, weights, PowerModel(), cal, "a")
    assert sol.indices.tolist() == [1] * 9
    free = solve_sequence(cache.D, cache.M, lv, weights, PowerModel(),
                          dataclasses.replace(cal, untrusted=()), "a")
    assert free.indices.tolist() == [0] * 9
    scores = {"D": cache.D, "M": cache.M}
    assert schedule_energy_from_scores(scores, sol.indices, lv, weights, PowerModel(),
                                       cal) == pytest.approx(sol.energy)
    assert schedule_energy_from_scores(scores, free.indices, lv, weights, PowerModel(),
                                       cal) > sol.energy
    every = dataclasses.replace(cal, untrusted=tuple(LEVELS))
    with pytest.raises(InputError, match="every level"):
        solve_sequence(cache.D, cache.M, lv, weights, PowerModel(), every, "a")


def test_the_check_round_trips_through_the_calibration_file_and_bad_ones_are_refused():
    cal, _ = _calibration((0.0,))
    back = EnergyCalibration.from_json(json.loads(json.dumps(cal.to_json())))
    assert back == cal
    old = {k: v for k, v in cal.to_json().items() if k != "relit_trust"}
    plain = EnergyCalibration.from_json(old)  # a file from before the check
    assert plain.untrusted == () and plain.trust_tolerance is None
    bad = cal.to_json()
    bad["relit_trust"]["untrusted_levels"] = [1.5]
    with pytest.raises(InputError, match="cal.json.*untrusted_levels"):
        EnergyCalibration.from_json(bad, "cal.json")
    bad = cal.to_json()
    del bad["relit_trust"]["checks"]
    with pytest.raises(InputError, match="cal.json.*relit_trust"):
        EnergyCalibration.from_json(bad, "cal.json")
