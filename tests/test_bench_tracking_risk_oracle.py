"""bench/tracking_risk_oracle.py: the risk is 0 where the sweep tracks best, never rewards a
chance dip in the tracked share, and falls as M rises."""

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import tracking_risk_oracle as tro  # noqa: E402

EDGES = [0.0, 0.01, 0.02, 0.04, 0.08]


def _rows(shares):
    return [(lo, hi, 10, s) for lo, hi, s in zip(EDGES[:-1], EDGES[1:], shares, strict=True)]


def test_risk_is_zero_at_the_top_and_relative_to_the_best_share():
    mid, tracked, risk = tro.risk_curve(_rows([0.3, 0.8, 0.9, 1.0]))
    np.testing.assert_allclose(mid, [0.005, 0.015, 0.03, 0.06])
    assert risk(np.array([0.06, 0.5])) == pytest.approx([0.0, 0.0])
    assert risk(np.array([0.0]))[0] == pytest.approx(0.7)         # below the first midpoint: flat
    assert risk(np.array([0.01]))[0] == pytest.approx(1 - 0.55)   # halfway between 0.3 and 0.8


def test_a_dip_in_the_tracked_share_is_not_a_reward():
    _, tracked, risk = tro.risk_curve(_rows([0.3, 0.9, 0.8, 0.95]))
    np.testing.assert_allclose(tracked, [0.3, 0.9, 0.9, 0.95])
    assert risk(np.array([0.03]))[0] == pytest.approx(1 - 0.9 / 0.95)


@given(st.lists(st.floats(0.01, 1.0), min_size=4, max_size=4),
       st.lists(st.floats(0.0, 0.1), min_size=2, max_size=2))
def test_risk_never_rises_with_more_matches(shares, ms):
    _, _, risk = tro.risk_curve(_rows(shares))
    lo, hi = sorted(ms)
    values = risk(np.array([lo, hi]))
    assert values[1] <= values[0] + 1e-12
    assert values.min() >= 0.0 and values.max() <= 1.0


def test_no_bins_or_no_tracking_is_refused():
    with pytest.raises(ValueError, match="no M bins"):
        tro.risk_curve([])
    with pytest.raises(ValueError, match="never tracked"):
        tro.risk_curve(_rows([0.0, 0.0, 0.0, 0.0]))
