"""The brightness-feedback baseline: a PI controller at a control rate, quantised to levels."""

from __future__ import annotations

import numpy as np
import pytest
from fixtures.scores import write_synthetic_decomposition
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.errors import ConfigError
from lightning_pipe.oracle.baselines import FeedbackParams, feedback_schedule, run_feedback
from lightning_pipe.relight import DecompositionTable

LEVELS = np.round(np.linspace(0, 1, 11), 1)


def _scene(reflect: float):
    """Brightness (8-bit mean / 255) of a simple scene lit at level k: gamma 2.2 response."""
    return lambda row, k: float(np.clip(0.01 + reflect * LEVELS[k], 0, 1) ** (1 / 2.2))


def test_converges_to_the_level_that_gives_the_target():
    params = FeedbackParams(target=0.45, period_frames=1, initial_level=0.0)
    idx = run_feedback(_scene(0.5), 60, LEVELS, params)
    # 0.45 = (0.01 + 0.5 k)^(1/2.2) at k ≈ 0.33: settles on 0.3 or 0.4
    assert set(idx[-20:].tolist()) <= {3, 4}
    assert idx[0] == 0


def test_darker_scene_needs_more_light():
    params = FeedbackParams(period_frames=1)
    dim = run_feedback(_scene(0.25), 80, LEVELS, params)
    bright = run_feedback(_scene(1.0), 80, LEVELS, params)
    assert dim[-10:].mean() > bright[-10:].mean()


def test_holds_the_level_between_updates_and_is_causal():
    seen = []

    def measure(row, k):
        seen.append(row)
        return 1.0  # far too bright: every update lowers the light

    idx = run_feedback(measure, 35, LEVELS, FeedbackParams(period_frames=10, initial_level=1.0))
    assert seen == [0, 10, 20, 30]
    for lo in (0, 1, 11, 21, 31):
        hi = {0: 1, 1: 11, 11: 21, 21: 31, 31: 35}[lo]
        assert len(set(idx[lo:hi].tolist())) == 1  # changes only right after an update
    assert idx[0] == 10 and idx[1] < 10  # the decision from frame 0 applies from frame 1


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 1), st.floats(0, 1), st.floats(0, 3), st.floats(0, 3), st.integers(1, 7))
def test_commands_stay_on_the_levels(target, reflect, kp, ki, period):
    params = FeedbackParams(target=max(target, 1e-3), kp=kp, ki=ki, period_frames=period)
    idx = run_feedback(_scene(reflect), 30, LEVELS, params)
    assert idx.dtype == np.int32 and idx.min() >= 0 and idx.max() < len(LEVELS)


def test_params_are_checked():
    with pytest.raises(ConfigError, match="feedback.period_frames"):
        FeedbackParams.from_mapping({"period_frames": 0})
    with pytest.raises(ConfigError, match="feedback.gain"):
        FeedbackParams.from_mapping({"gain": 1})
    assert FeedbackParams.from_mapping(None) == FeedbackParams()


def test_on_a_decomposition_the_dark_room_gets_more_light(tmp_path):
    params = FeedbackParams(period_frames=2)
    levels = np.array([0.0, 0.25, 0.5, 0.75, 1.0], np.float32)
    out = {}
    for name, ambient, gain in (("dark", 0.001, 0.3), ("bright", 0.2, 1.5)):
        path = write_synthetic_decomposition(tmp_path / f"{name}.parquet", frames=12, height=24,
                                             width=32, ambient=ambient, light_gain=gain)
        s = feedback_schedule(DecompositionTable(path), levels, params, seed=0, batch_frames=5)
        assert s.name == "feedback" and len(s) == 12
        out[name] = s.level[-4:].mean()
    assert out["dark"] > out["bright"]
