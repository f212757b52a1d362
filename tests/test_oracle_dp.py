"""The exact min-sum DP, the energy terms, weights and the power model."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.oracle.dp import (
    _chain_kernel_py,
    _optimal_schedule_numpy,
    brute_force_held_regret,
    brute_force_schedule,
    cost_to_go,
    held_level_regret,
    kernel_available,
    optimal_schedule,
    schedule_energy,
)
from lightning_pipe.oracle.energy import (
    PowerModel,
    Weights,
    energy_terms,
    read_weights_file,
    schedule_energy_from_scores,
)

costs = st.floats(-10, 10, allow_nan=False, width=32)


@st.composite
def chains(draw, max_t=5, max_k=4, min_t=1):
    t = draw(st.integers(min_t, max_t))
    k = draw(st.integers(1, max_k))
    unary = draw(arrays(np.float64, (t, k), elements=costs))
    pairwise = draw(arrays(np.float64, (t - 1, k, k), elements=costs))
    return unary, pairwise


needs_numba = pytest.mark.skipif(not kernel_available(), reason="numba not importable")
BACKENDS = ["numpy", pytest.param("numba", marks=needs_numba)]


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=200, deadline=None)
@given(chain=chains())
def test_dp_equals_brute_force(chain, backend):
    unary, pairwise = chain
    indices, energy = optimal_schedule(unary, pairwise, backend=backend)
    best, best_energy = brute_force_schedule(unary, pairwise)
    assert energy == pytest.approx(best_energy, abs=1e-9)
    assert schedule_energy(indices, unary, pairwise) == pytest.approx(energy, abs=1e-9)
    # where the optimum is unique by a margin, the schedule itself must be the same
    energies = sorted(schedule_energy(np.array(c), unary, pairwise)
                      for c in itertools.product(range(unary.shape[1]), repeat=len(unary)))
    if len(energies) == 1 or energies[1] - energies[0] > 1e-6:
        assert indices.tolist() == best.tolist()


@settings(max_examples=100, deadline=None)
@given(chains(max_t=60, max_k=11, min_t=2))
def test_dp_is_never_worse_than_any_constant_schedule(chain):
    unary, pairwise = chain
    indices, energy = optimal_schedule(unary, pairwise)
    for k in range(unary.shape[1]):
        assert energy <= schedule_energy(np.full(len(unary), k), unary, pairwise) + 1e-9
    assert indices.shape == (len(unary),)
    assert indices.min() >= 0 and indices.max() < unary.shape[1]


@settings(max_examples=50, deadline=None)
@given(chains(max_t=30, max_k=6, min_t=2), st.integers(0, 2**31 - 1))
def test_dp_is_never_worse_than_random_schedules(chain, seed):
    unary, pairwise = chain
    _, energy = optimal_schedule(unary, pairwise)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        other = rng.integers(0, unary.shape[1], len(unary))
        assert energy <= schedule_energy(other, unary, pairwise) + 1e-9


@needs_numba
@settings(max_examples=150, deadline=None)
@given(chain=chains(max_t=80, max_k=11), dtype=st.sampled_from([np.float32, np.float64]))
def test_kernel_equals_numpy_path_bit_for_bit(chain, dtype):
    # same arithmetic in the same order: the schedule and the energy are identical, ties too
    unary, pairwise = (a.astype(dtype) for a in chain)
    k_indices, k_energy = optimal_schedule(unary, pairwise, backend="numba")
    n_indices, n_energy = optimal_schedule(unary, pairwise, backend="numpy")
    assert k_indices.dtype == n_indices.dtype == np.int64
    assert k_indices.tolist() == n_indices.tolist() and k_energy == n_energy


@needs_numba
def test_kernel_equals_numpy_on_a_long_chain_with_ties():
    # quantised costs make many exact ties; longer than one numpy block (4096 steps)
    rng = np.random.default_rng(3)
    unary = rng.integers(0, 4, (10_000, 11)).astype(np.float32) / 4
    pairwise = rng.integers(0, 4, (9_999, 11, 11)).astype(np.float32) / 4
    k_indices, k_energy = optimal_schedule(unary, pairwise, backend="numba")
    n_indices, n_energy = _optimal_schedule_numpy(unary, pairwise)
    assert np.array_equal(k_indices, n_indices) and k_energy == n_energy
    assert optimal_schedule(unary, pairwise)[1] == k_energy  # "auto" agrees as well


def test_kernel_source_runs_as_plain_python():
    # the numba source is ordinary Python: it gives the numpy answer without numba too
    rng = np.random.default_rng(1)
    unary, pairwise = rng.random((30, 5)), rng.random((29, 5, 5))
    back, path = np.empty((29, 5), np.int8), np.empty(30, np.int64)
    energy = _chain_kernel_py(unary, pairwise, back, path)
    ref_indices, ref_energy = _optimal_schedule_numpy(unary, pairwise)
    assert path.tolist() == ref_indices.tolist() and energy == ref_energy


def test_auto_falls_back_to_numpy_without_numba(monkeypatch):
    import lightning_pipe.oracle.dp as dp

    monkeypatch.setattr(dp, "_compiled_kernel", lambda: None)
    monkeypatch.setattr(dp, "_KERNEL_MIN_STEPS", 0)
    unary, pairwise = np.zeros((4, 3)), np.zeros((3, 3, 3))
    assert optimal_schedule(unary, pairwise)[0].tolist() == [0, 0, 0, 0]
    with pytest.raises(RuntimeError, match="numba"):
        optimal_schedule(unary, pairwise, backend="numba")
    with pytest.raises(ValueError, match="backend"):
        optimal_schedule(unary, pairwise, backend="cuda")


def test_float32_inputs_accumulate_in_float64():
    rng = np.random.default_rng(0)
    unary = rng.random((5000, 11)).astype(np.float32)
    pairwise = rng.random((4999, 11, 11)).astype(np.float32)
    i32, e32 = optimal_schedule(unary, pairwise)
    i64, e64 = optimal_schedule(unary.astype(np.float64), pairwise.astype(np.float64))
    assert np.array_equal(i32, i64) and e32 == e64


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_frame_and_ties(backend):
    indices, energy = optimal_schedule(np.array([[3.0, 1.0, 2.0]]), np.zeros((0, 3, 3)),
                                       backend=backend)
    assert indices.tolist() == [1] and energy == 1.0
    # all schedules equal: ties go to the lowest level (least light)
    indices, energy = optimal_schedule(np.zeros((4, 3)), np.zeros((3, 3, 3)), backend=backend)
    assert indices.tolist() == [0, 0, 0, 0] and energy == 0.0


def test_dp_follows_a_cheap_path_through_the_chain():
    # level 1 is cheap at t=0,1, level 2 at t=2,3; switching costs 0.5
    unary = np.array([[1, 0, 1], [1, 0, 1], [1, 1, 0], [1, 1, 0]], float)
    pairwise = np.where(np.eye(3, dtype=bool), 0.0, 0.5)[None].repeat(3, axis=0)
    indices, energy = optimal_schedule(unary, pairwise)
    assert indices.tolist() == [1, 1, 2, 2] and energy == pytest.approx(0.5)


def test_shape_errors():
    with pytest.raises(ValueError, match="pairwise"):
        optimal_schedule(np.zeros((3, 2)), np.zeros((3, 2, 2)))
    with pytest.raises(ValueError, match="unary"):
        optimal_schedule(np.zeros(3), np.zeros((2, 1, 1)))
    with pytest.raises(ValueError, match="indices"):
        schedule_energy(np.array([0, 5]), np.zeros((2, 2)), np.zeros((1, 2, 2)))


def test_energy_terms_follow_the_paper():
    levels = np.array([0.0, 0.5, 1.0])
    d = np.array([[0.9, 0.5, 0.2], [0.8, 0.4, 0.3]])
    m = np.array([[[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]]])
    w = Weights(lambda_D=2.0, lambda_P=1.0, lambda_M=3.0, lambda_S=0.5)
    power = PowerModel(slope=20.0, intercept=10.0)
    unary, pairwise = energy_terms(d, m, levels, w, power)
    assert unary[1, 2] == pytest.approx(2.0 * 0.3 + 1.0 * 30.0 / 30.0)
    assert unary[0, 0] == pytest.approx(2.0 * 0.9 + 10.0 / 30.0)
    assert pairwise[0, 0, 2] == pytest.approx(3.0 * (1 - 0.3) + 0.5 * 1.0)
    assert pairwise[0, 2, 1] == pytest.approx(3.0 * (1 - 0.8) + 0.5 * 0.5)
    scores = {"D": d, "M": m}
    e = schedule_energy_from_scores(scores, np.array([0, 2]), levels, w.to_json(), power.to_json())
    assert e == pytest.approx(unary[0, 0] + unary[1, 2] + pairwise[0, 0, 2])


def test_power_model_is_the_papers_led():
    power = PowerModel()
    assert power.watts(np.array([0.62]))[0] == pytest.approx(22.79, abs=0.01)
    assert power.normalised(np.array([0.0, 1.0])).tolist() == pytest.approx([9.5455 / 30.9091, 1.0])
    with pytest.raises(ConfigError, match="power.slope"):
        PowerModel.from_mapping({"slope": -1})
    with pytest.raises(ConfigError, match="power.watts"):
        PowerModel.from_mapping({"watts": 3})


@pytest.mark.parametrize(("weights", "key"), [
    ({"lambda_D": 1, "lambda_P": 1, "lambda_M": 1}, "lambda_S"),
    ({"lambda_D": 1, "lambda_P": -0.1, "lambda_M": 1, "lambda_S": 1}, "lambda_P"),
    ({"lambda_D": float("nan"), "lambda_P": 1, "lambda_M": 1, "lambda_S": 1}, "lambda_D"),
    ({"lambda_D": True, "lambda_P": 1, "lambda_M": 1, "lambda_S": 1}, "lambda_D"),
    ({"lambda_D": 0, "lambda_P": 0, "lambda_M": 0, "lambda_S": 0}, "weights"),
    ([1, 2, 3, 4], "weights"),
])
def test_bad_weights_name_the_key(weights, key):
    with pytest.raises(ConfigError, match=key):
        Weights.from_mapping(weights)


def test_weights_files_json_yaml_and_nested(tmp_path):
    good = {"lambda_D": 1.0, "lambda_P": 0.2, "lambda_M": 2.0, "lambda_S": 0.5}
    (tmp_path / "w.json").write_text(json.dumps(good))
    (tmp_path / "w.yaml").write_text("lambda_D: 1.0\nlambda_P: 0.2\nlambda_M: 2.0\nlambda_S: 0.5\n")
    (tmp_path / "tuned.json").write_text(json.dumps({"weights": good, "best_value": 0.3}))
    for name in ("w.json", "w.yaml", "tuned.json"):
        assert read_weights_file(tmp_path / name).to_json() == good
    (tmp_path / "bad.json").write_text(json.dumps({**good, "lambda_M": -1}))
    with pytest.raises(InputError, match="lambda_M"):
        read_weights_file(tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text("{lambda_D: ")
    with pytest.raises(InputError, match="not readable"):
        read_weights_file(tmp_path / "broken.json")
    with pytest.raises(InputError, match="does not exist"):
        read_weights_file(tmp_path / "missing.json")


def test_brute_force_reference_is_itself_exhaustive():
    unary = np.array([[0.0, 1.0], [1.0, 0.0]])
    pairwise = np.array([[[0.0, 5.0], [5.0, 0.0]]])
    best, energy = brute_force_schedule(unary, pairwise)
    assert energy == 1.0 and best.tolist() in ([0, 0], [1, 1])


@settings(max_examples=60, deadline=None)
@given(chains(max_t=5, max_k=3), st.data())
def test_held_level_regret_matches_enumeration(chain, data):
    unary, pairwise = chain
    t_len, k = unary.shape
    start = data.draw(st.integers(0, t_len - 1))
    previous = data.draw(st.integers(0, k - 1))
    hold = data.draw(st.integers(1, 4))
    got = held_level_regret(unary, pairwise, start, previous, hold)
    np.testing.assert_allclose(got, brute_force_held_regret(unary, pairwise, start, previous,
                                                            hold), atol=1e-9)
    assert got.min() == 0.0 and np.all(got >= 0)


@settings(max_examples=40, deadline=None)
@given(chains(max_t=6, max_k=4))
def test_cost_to_go_starts_at_the_dp_minimum(chain):
    unary, pairwise = chain
    _, energy = optimal_schedule(unary, pairwise, backend="numpy")
    assert cost_to_go(unary, pairwise)[0].min() == pytest.approx(energy, abs=1e-9)


def test_one_frame_hold_prefers_the_oracle_level():
    """With hold 1 and the oracle's own previous level, its next level has regret 0."""
    rng = np.random.default_rng(3)
    unary, pairwise = rng.random((30, 5)), rng.random((29, 5, 5))
    path, _ = optimal_schedule(unary, pairwise, backend="numpy")
    to_go = cost_to_go(unary, pairwise)
    for t in range(1, 30):
        regret = held_level_regret(unary, pairwise, t, int(path[t - 1]), 1, to_go=to_go)
        assert regret[path[t]] == pytest.approx(0.0, abs=1e-12)


def test_held_level_regret_refuses_bad_arguments():
    unary, pairwise = np.zeros((4, 3)), np.zeros((3, 3, 3))
    for start, previous, hold in ((4, 0, 1), (0, 3, 1), (0, 0, 0)):
        with pytest.raises(ValueError, match="need 0 <= start"):
            held_level_regret(unary, pairwise, start, previous, hold)
