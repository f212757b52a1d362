"""bench/tuning_noise.py: the objective it recomputes is the study's, and a clear winner
survives resampling while a lucky one does not."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import tuning_noise  # noqa: E402

from lightning_pipe.tuning.study import objective_value, run_cost, tuning_params  # noqa: E402

PARAMS = tuning_params({"cost_scale": "log", "power_weight": 0.5})


def _trial(number, wrmse_a, wrmse_b, level=0.5):
    def seq(ws):
        return {"run_metrics": [{"WRMSE": w, "tracked_fraction": 1.0} for w in ws],
                "power_norm": 0.6, "mean_level": level}
    return {"number": number, "sequences": {"a": seq(wrmse_a), "b": seq(wrmse_b)}}


@pytest.mark.parametrize("aggregate", ["mean", "median"])
@pytest.mark.parametrize("scale", ["log", "linear"])
def test_trial_objective_is_the_studys(scale, aggregate):
    """The runs of a sequence are aggregated as the study did (tuning.run_aggregate)."""
    params = tuning_params({"cost_scale": "log", "power_weight": 0.5,
                            "run_aggregate": aggregate})
    t = _trial(0, [0.1, 0.2, 0.15], [4.4, 6.6, 5.0])
    run_costs = [sorted(run_cost(w, 1.0, 5.0, 2.0, scale) for w in ws)
                 for ws in ([0.1, 0.2, 0.15], [4.4, 6.6, 5.0])]
    costs = [sum(c) / 3 if aggregate == "mean" else c[1] for c in run_costs]
    assert tuning_noise.trial_objective(t["sequences"], params, scale) == pytest.approx(
        objective_value(costs, [0.6, 0.6], 0.5))


def test_clear_winner_survives_and_tie_does_not():
    clear = [_trial(0, [0.1, 0.1, 0.1], [0.2, 0.2, 0.2]),
             _trial(1, [0.3, 0.3, 0.3], [0.6, 0.6, 0.6])]
    row = tuning_noise.selection_noise(clear, PARAMS, "log", 200, 0)
    assert row["winner_trial"] == 0 and row["same_winner_share"] == 1.0
    assert row["noise_to_gap"] == 0.0
    lucky = [_trial(0, [0.1, 0.3, 0.2], [0.2, 0.2, 0.2]),
             _trial(1, [0.3, 0.1, 0.2], [0.2, 0.2, 0.2])]
    row = tuning_noise.selection_noise(lucky, PARAMS, "log", 400, 0)
    assert 0.2 < row["same_winner_share"] < 0.8


def test_power_weight_is_the_studys_own_for_its_scale_unless_given():
    linear = tuning_params({"cost_scale": "linear", "power_weight": 0.2})
    assert tuning_noise.study_or_given(None, "linear", linear, 0.1) == 0.2
    assert tuning_noise.study_or_given(None, "log", linear, 0.5) == 0.5
    assert tuning_noise.study_or_given(0.3, "linear", linear, 0.1) == 0.3
