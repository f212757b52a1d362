"""Optuna tuning of the oracle weights: params, objective, worker split, a shared study."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lightning_pipe.errors import ConfigError
from lightning_pipe.tuning import study as tuning


def test_run_cost_caps_wrmse_and_charges_lost_tracking():
    lin = "linear"
    assert tuning.run_cost(0.5, 1.0, 5.0, 2.0, lin) == pytest.approx(0.5)
    assert tuning.run_cost(math.inf, 0.0, 5.0, 2.0, lin) == pytest.approx(7.0)  # cap + charge
    assert tuning.run_cost(None, None, 3.0, 1.0, lin) == pytest.approx(4.0)
    # Half tracked with a good scale costs more than fully tracked with the same WRMSE.
    assert tuning.run_cost(1.0, 0.5, 5.0, 2.0, lin) > tuning.run_cost(1.0, 1.0, 5.0, 2.0, lin)


def test_log_cost_is_ln_of_the_capped_wrmse_plus_the_lost_charge():
    assert tuning.run_cost(0.5, 1.0, 5.0, 2.0) == pytest.approx(math.log(0.5))
    assert tuning.run_cost(math.inf, 0.0, 5.0, 2.0) == pytest.approx(math.log(5.0) + 2.0)
    assert tuning.run_cost(None, None, 3.0, 1.0, "log") == pytest.approx(math.log(3.0) + 1.0)
    assert tuning.run_cost(0.0, 1.0, 5.0, 2.0) == pytest.approx(math.log(tuning.WRMSE_FLOOR_M))
    with pytest.raises(ConfigError, match="tuning.cost_scale"):
        tuning.run_cost(0.5, 1.0, 5.0, 2.0, "sqrt")


def test_the_mean_over_runs_charges_a_lost_map_that_the_median_hides():
    """The measured case (80caa01 study): trial 0 lost metal_door_entry's map in one run of
    three and won under the median; a trial that kept every run wins under the mean."""
    cost = lambda w, f: tuning.run_cost(w, f, 5.0, 2.0, "linear")  # noqa: E731
    lucky = [[cost(0.13, 1.0)] * 3, [cost(0.18, 1.0)] * 3,
             [cost(0.194, 1.0), cost(0.187, 1.0), cost(5.57, 0.84)]]
    steady = [[cost(0.11, 1.0)] * 3, [cost(0.17, 1.0)] * 3, [cost(0.18, 1.0)] * 3]
    assert tuning.tuning_params({})["run_aggregate"] == "mean"

    power = {"lucky": [0.51, 0.35, 0.55], "steady": [0.81, 0.64, 0.87]}  # the trials' P/P(1)

    def value(name, runs, how):
        agg = tuning.RUN_AGGREGATES[how]
        return tuning.objective_value([agg(r) for r in runs], power[name], 0.1)

    assert value("lucky", lucky, "median") < value("steady", steady, "median")
    assert value("steady", steady, "mean") < value("lucky", lucky, "mean")
    assert tuning.RUN_AGGREGATES["mean"]([cost(0.194, 1.0), cost(5.57, 0.84)]) == \
        pytest.approx((0.194 + 5.0 + 2.0 * 0.16) / 2)


def test_log_cost_stops_a_capped_sequence_deciding_the_argmin():
    """The measured case: weights A and B track the good sequences alike but A halves their
    WRMSE; B is luckier at the capped one (4.4 m against the cap). In metres B wins on that
    luck; in ln(WRMSE) the halving on two sequences outweighs it."""
    a = [(0.10, 1.0), (0.12, 1.0), (6.6, 1.0)]
    b = [(0.20, 1.0), (0.24, 1.0), (4.4, 1.0)]

    def value(runs, scale):
        return tuning.objective_value([tuning.run_cost(w, f, 5.0, 2.0, scale) for w, f in runs],
                                      [1.0] * 3, 0.0)

    assert value(b, "linear") < value(a, "linear")
    assert value(a, "log") < value(b, "log")


@given(st.floats(1e-3, 5.0), st.floats(1.0001, 10.0), st.floats(0, 1), st.floats(0, 5))
def test_log_cost_depends_on_the_ratio_only(w, factor, f, lost):
    """Scaling one sequence's WRMSE by a factor changes its log cost by ln(factor), whatever
    that sequence's scale: each sequence counts by its relative change."""
    cap = 1e6
    d1 = tuning.run_cost(w * factor, f, cap, lost) - tuning.run_cost(w, f, cap, lost)
    d2 = tuning.run_cost(10 * w * factor, f, cap, lost) - tuning.run_cost(10 * w, f, cap, lost)
    assert d1 == pytest.approx(math.log(factor)) and d2 == pytest.approx(d1)


def test_objective_adds_power():
    assert tuning.objective_value([0.5, 5.0], [0.5, 1.0], 0.0) == pytest.approx(2.75)
    assert tuning.objective_value([3.0], [0.4], 0.5) == pytest.approx(3.2)
    with pytest.raises(ValueError):
        tuning.objective_value([], [], 1.0)


@given(st.lists(st.tuples(st.floats(0, 100), st.floats(0, 1)), min_size=1, max_size=5),
       st.floats(0.1, 10), st.floats(0, 5), st.sampled_from(["log", "linear"]))
def test_objective_never_exceeds_cap_plus_charge_plus_power(runs, cap, lost, scale):
    costs = [tuning.run_cost(w, f, cap, lost, scale) for w, f in runs]
    value = tuning.objective_value(costs, [1.0] * len(costs), 1.0)
    bound = math.log(cap) if scale == "log" else cap
    assert value <= bound + lost + 1.0 + 1e-9


def test_convergence_and_leave_one_out():
    trials = [{"number": i, "value": v, "costs": {"a": ca, "b": cb},
               "power_norm": {"a": 0.5, "b": 0.5}}
              for i, (v, ca, cb) in enumerate([(3.0, 1.0, 5.0), (2.0, 2.0, 2.0), (2.5, 4.0, 1.0)])]
    assert [b for *_, b in tuning.convergence(trials)] == [3.0, 2.0, 2.0]
    rows = {r["held_out"]: r for r in tuning.leave_one_out(trials, 0.0)}
    # Holding out a, the best on b alone is trial 2 (cost 1); on a it costs 4 vs the best 1.
    assert rows["a"]["chosen_trial"] == 2 and rows["a"]["regret"] == pytest.approx(3.0)
    assert rows["b"]["chosen_trial"] == 0 and rows["b"]["regret"] == pytest.approx(4.0)


def test_run_key_depends_on_schedule_settings_and_repeat():
    idx = np.array([0.0, 0.5, 1.0])
    base = tuning.run_key("abc", idx, {"pace_ms": 30}, {"min_run": 10}, 0)
    assert base == tuning.run_key("abc", idx.copy(), {"pace_ms": 30}, {"min_run": 10}, 0)
    assert base != tuning.run_key("abc", np.array([0, 0.5, 0.5]), {"pace_ms": 30}, {"min_run": 10}, 0)
    assert base != tuning.run_key("abc", idx, {"pace_ms": 20}, {"min_run": 10}, 0)
    assert base != tuning.run_key("abc", idx, {"pace_ms": 30}, {"min_run": 10}, 1)
    assert base != tuning.run_key("abd", idx, {"pace_ms": 30}, {"min_run": 10}, 0)


def test_run_key_holds_the_light_levels_and_the_vocabulary():
    """The same level indices under other ``levels`` are another schedule, and another
    vocabulary another run (found by a review: the cache held neither)."""
    levels_a, levels_b = np.linspace(0, 1, 11), np.linspace(0, 1, 6)
    idx = np.array([0, 3, 5])
    key = tuning.run_key("abc", levels_a[idx], {}, {}, 0, "vocab1")
    assert key != tuning.run_key("abc", levels_b[idx], {}, {}, 0, "vocab1")
    assert key != tuning.run_key("abc", levels_a[idx], {}, {}, 0, "vocab2")
    # Scored against another ground truth, or made for another study: another run.
    assert key != tuning.run_key("abc", levels_a[idx], {}, {}, 0, "vocab1", "gt2")
    assert key != tuning.run_key("abc", levels_a[idx], {}, {}, 0, "vocab1", "", 1)


@given(st.integers(1, 100), st.integers(1, 8))
def test_worker_shares_add_up(n, workers):
    shares = [tuning.worker_share(n, workers, w) for w in range(workers)]
    assert sum(shares) == n and max(shares) - min(shares) <= 1


@pytest.mark.parametrize(("raw", "key"), [
    ({"trials": 0}, "tuning.trials"),
    ({"bogus": 1}, "tuning.bogus"),
    ({"space": {"lambda_M": [0.1, 1]}}, "tuning.space.lambda_M"),
    ({"space": {"lambda_D": [2, 1]}}, "tuning.space.lambda_D"),
    ({"wrmse_cap": -1}, "tuning.wrmse_cap"),
    ({"slam_repeats": 0}, "tuning.slam_repeats"),
    ({"slam_one_process": "yes"}, "tuning.slam_one_process"),
    ({"stability_seeds": [-1]}, "tuning.stability_seeds"),
    ({"lost_weight": -1}, "tuning.lost_weight"),
    ({"cost_scale": "sqrt"}, "tuning.cost_scale"),
    ({"run_aggregate": "max"}, "tuning.run_aggregate"),
])
def test_bad_params_name_the_key(raw, key):
    with pytest.raises(ConfigError) as err:
        tuning.tuning_params(raw)
    assert err.value.key == key


def test_shared_study_finds_the_better_region(tmp_path, monkeypatch):
    """Two workers share one SQLite study; the best trial is the one the objective favours."""

    def fake_evaluate(weights, ctx, trial_number):
        # WRMSE is smallest near lambda_D = 1, lambda_S = 0.1; power grows with lambda_P small.
        wrmse = abs(math.log(weights.lambda_D)) + abs(math.log(weights.lambda_S / 0.1))
        return {"s": {"C": 1.0, "ATE": wrmse, "WRMSE": wrmse, "cost": wrmse,
                      "mean_level": 0.5, "power_norm": 0.6, "energy": 0.0}}

    monkeypatch.setattr(tuning, "evaluate_weights", fake_evaluate)
    params = tuning.tuning_params({"trials": 16, "workers": 2, "startup_trials": 4})
    ctx = tuning.TrialContext([], np.linspace(0, 1, 3), {}, {}, {}, None, tmp_path, params)
    storage = tmp_path / "study.sqlite"
    for worker in range(2):
        tuning.run_worker(str(storage), "s", ctx, worker, tuning.worker_share(16, 2, worker))
    best = tuning.best_weights(str(storage), "s")
    assert best["trials_complete"] == 16
    assert best["weights"]["lambda_M"] == 1.0
    values = [t["value"] for t in best["trials"]]
    assert best["objective"] == min(values)
    assert best["objective"] < np.median(values)


def test_a_resumed_worker_runs_only_what_its_share_lacks(tmp_path, monkeypatch):
    """A worker stopped mid-study (two trials done, one left RUNNING by the kill) and rerun
    with the same index ends with exactly its share complete; the stale trial is FAIL and
    the other worker's trials are untouched."""
    import optuna

    calls = []

    def fake_evaluate(weights, ctx, trial_number):
        calls.append(trial_number)
        return {"s": {"C": 1.0, "ATE": 0.1, "WRMSE": 0.1, "cost": weights.lambda_D,
                      "mean_level": 0.5, "power_norm": 0.6, "energy": 0.0}}

    monkeypatch.setattr(tuning, "evaluate_weights", fake_evaluate)
    params = tuning.tuning_params({"trials": 10, "workers": 2, "startup_trials": 2})
    ctx = tuning.TrialContext([], np.linspace(0, 1, 3), {}, {}, {}, None, tmp_path, params)
    storage = str(tmp_path / "study.sqlite")
    assert tuning.run_worker(storage, "s", ctx, 1, 5) == 5
    assert tuning.run_worker(storage, "s", ctx, 0, 2) == 2      # stopped after two trials
    study = optuna.load_study(study_name="s", storage=tuning.open_storage(storage))
    killed = study.ask()                                          # ... in the middle of a third
    killed.set_user_attr("worker", 0)
    calls.clear()
    assert tuning.run_worker(storage, "s", ctx, 0, 5) == 3
    assert len(calls) == 3
    trials = optuna.load_study(study_name="s", storage=tuning.open_storage(storage)).trials
    state = optuna.trial.TrialState
    complete = [t for t in trials if t.state == state.COMPLETE]
    assert sorted(t.user_attrs["worker"] for t in complete) == [0] * 5 + [1] * 5
    assert [t.state for t in trials if t.number == killed.number] == [state.FAIL]
    assert tuning.run_worker(storage, "s", ctx, 0, 5) == 0        # a finished worker reruns nothing
    assert tuning.best_weights(storage, "s")["trials_complete"] == 10


def test_best_of_empty_study_is_a_clear_error(tmp_path):
    import optuna

    from lightning_pipe.errors import InputError

    storage = tmp_path / "empty.sqlite"
    optuna.create_study(study_name="e", storage=tuning.open_storage(storage))
    with pytest.raises(InputError, match="no completed trial"):
        tuning.best_weights(str(storage), "e")


def test_recheck_replaces_a_lucky_winner_with_the_better_trial(tmp_path, monkeypatch):
    """Trial 'lucky' won the study on few runs; with more runs its true cost shows, and the
    recheck picks the trial that is better on all its runs. The study's best stays on record."""
    truth = {1.0: 0.5, 2.0: 0.2}          # lambda_D -> true cost per run
    study_cost = {1.0: 0.1, 2.0: 0.3}     # what the study saw (1.0 was lucky)
    seen = []

    def fake_evaluate(weights, ctx, trial_number):
        seen.append(ctx.params["slam_repeats"])
        return {"s": {"cost": truth[weights.lambda_D], "power_norm": 0.0}}

    monkeypatch.setattr(tuning, "evaluate_weights", fake_evaluate)
    best = {"weights": {}, "objective": 0.1, "trial": 0, "trials": [
        {"number": n, "value": study_cost[d], "lambda_D": d, "lambda_P": 1.0, "lambda_S": 1.0}
        for n, d in enumerate((1.0, 2.0))] + [
        {"number": 2, "value": 9.0, "lambda_D": 3.0, "lambda_P": 1.0, "lambda_S": 1.0}]}
    params = tuning.tuning_params({"slam_repeats": 3, "power_weight": 0.0,
                                   "recheck": {"trials": 2, "repeats": 4}})
    ctx = tuning.TrialContext([], np.linspace(0, 1, 3), {}, {}, {}, None, tmp_path, params)
    out = tuning.recheck_best(best, ctx)
    assert seen == [7, 7]                                 # only the 2 best, 3 + 4 runs each
    assert out["trial"] == 1 and out["weights"]["lambda_D"] == 2.0
    assert out["objective"] == pytest.approx(0.2)
    assert out["study_best"] == {"trial": 0, "objective": 0.1}
    assert [r["trial"] for r in out["recheck"]] == [0, 1]


@pytest.mark.parametrize(("raw", "key"), [
    ({"recheck": {"trials": -1}}, "tuning.recheck.trials"),
    ({"recheck": {"repeats": 0}}, "tuning.recheck.repeats"),
    ({"recheck": {"bogus": 1}}, "tuning.recheck.bogus"),
    ({"recheck": 3}, "tuning.recheck"),
])
def test_bad_recheck_names_the_key(raw, key):
    with pytest.raises(ConfigError) as err:
        tuning.tuning_params(raw)
    assert err.value.key == key


def test_a_worker_clears_the_trials_a_killed_worker_left(tmp_path):
    work = tmp_path / "work0"
    (work / "trial0003" / "seq_a" / "rendered").mkdir(parents=True)
    (work / "notes.txt").parent.mkdir(exist_ok=True)
    (work / "notes.txt").write_text("kept")
    assert tuning.clear_stale_trials(work, keep_runs=True) == []
    assert (work / "trial0003").exists()
    assert tuning.clear_stale_trials(work, keep_runs=False) == [work / "trial0003"]
    assert not (work / "trial0003").exists() and (work / "notes.txt").exists()
    assert tuning.clear_stale_trials(tmp_path / "absent", keep_runs=False) == []
