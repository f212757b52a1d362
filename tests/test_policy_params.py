"""Policy parameters: defaults, round trip, and a ConfigError naming the key for bad values."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from lightning_pipe.errors import ConfigError
from lightning_pipe.policy.params import PolicyParams


def test_defaults_are_the_paper_setting():
    p = PolicyParams.from_json({})
    assert p.num_levels == 11 and p.levels[0] == 0.0 and p.levels[-1] == 1.0
    assert p.strides == (8, 9, 10, 11, 12) and p.decision_interval == 10
    assert PolicyParams.from_json(p.to_json()) == p


@pytest.mark.parametrize(("key", "value"), [
    ("strides", []), ("strides", [10, 10]), ("strides", [0]), ("strides", "10"),
    ("levels", [0.5, 0.2]), ("levels", [0.0, 1.5]), ("levels", [1.0]),
    ("input_width", 4), ("input_height", 12.5), ("epochs", 0), ("batch_size", True),
    ("learning_rate", 0), ("dropout", 1.0), ("class_weighting", "focal"), ("observations", "dagger"),
    ("label_smoothing", -0.1), ("sensor_noise", "yes"), ("decision_interval", 0),
    ("actuation_delay", 0), ("initial_level", float("nan")), ("hidden", [0]),
])
def test_bad_values_name_their_key(key, value):
    with pytest.raises(ConfigError) as err:
        PolicyParams.from_json({key: value})
    assert err.value.key == f"policy.{key}"


def test_cross_checks():
    with pytest.raises(ConfigError, match="actuation_delay"):
        PolicyParams.from_json({"decision_interval": 2, "actuation_delay": 3})
    with pytest.raises(ConfigError, match="initial_level"):
        PolicyParams.from_json({"levels": [0.2, 0.4], "initial_level": 0.9})
    with pytest.raises(ConfigError, match="mapping"):
        PolicyParams.from_json([1, 2])


def test_unknown_keys_are_refused_by_name():
    with pytest.raises(ConfigError) as err:
        PolicyParams.from_json({"stides": [10]})
    assert err.value.key == "policy.stides" and "strides" in err.value.problem


@given(st.floats(0.0, 1.0))
def test_level_index_is_the_nearest_level(k):
    p = PolicyParams.from_json({})
    i = p.level_index(k)
    assert all(abs(p.levels[i] - k) <= abs(lv - k) + 1e-12 for lv in p.levels)


def test_workflow_keys_pass_through_checked():
    assert PolicyParams.from_json({"enabled": False, "online": {"runs": {}}}) == PolicyParams()
    with pytest.raises(ConfigError, match="policy.enabled"):
        PolicyParams.from_json({"enabled": "no"})
