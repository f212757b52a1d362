"""Behaviour-cloning tuples: the stride plan, the relit inputs, and refusal of bad inputs."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_policy_common import LEVELS, tiny_params, write_oracle_with_scores, write_sequence

from lightning_pipe.capture import capture_linear
from lightning_pipe.errors import InputError
from lightning_pipe.oracle.dp import held_level_regret
from lightning_pipe.policy.data import (
    ChainEnergy,
    SequenceSource,
    TupleTable,
    check_frame_rate,
    every_level_plan,
    hold_for_recording,
    observation_plan,
    oracle_energy,
    parse_strides,
    tuple_plan,
    write_tuples,
)
from lightning_pipe.policy.preprocess import ImageProblem, policy_input
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.schedules import Schedule, read_schedule, write_schedule
from lightning_pipe.sensor import SensorModel


@given(st.lists(st.integers(0, 10), min_size=0, max_size=40),
       st.sets(st.integers(1, 12), min_size=1, max_size=5))
def test_plan_pairs_each_frame_with_the_level_held_since_t_minus_stride(idx, strides):
    idx = np.asarray(idx, dtype=np.int64)
    plan = tuple_plan(idx, sorted(strides))
    assert len(plan) == sum(max(0, len(idx) - d) for d in strides)
    for t, d, prev, target in plan:
        assert t - d >= 0 and prev == idx[t - d] and target == idx[t]


@given(st.lists(st.integers(0, 4), min_size=0, max_size=40),
       st.sets(st.integers(1, 12), min_size=1, max_size=5))
def test_observations_group_the_tuples_without_losing_any(idx, strides):
    plan = tuple_plan(np.asarray(idx), sorted(strides))
    obs = observation_plan(plan)
    assert sum(len(s) for *_, s in obs) == len(plan)
    assert len({(t, prev) for t, prev, _, _ in obs}) == len(obs)
    expanded = sorted((t, d, prev, target) for t, prev, target, s in obs for d in s)
    assert expanded == sorted(map(tuple, plan.tolist()))


def test_tuples_are_the_relit_frame_at_the_previous_oracle_level(tmp_path):
    params = tiny_params(sensor_noise=False)
    src = write_sequence(tmp_path, "a", frames=12)
    counts = write_tuples(tmp_path / "tuples.parquet", [src], params)
    assert counts["tuples"] == (12 - 2) + (12 - 3)
    table = TupleTable(tmp_path / "tuples.parquet", params)
    assert len(table) == counts["observations"] < counts["tuples"]
    sc = table.scalars()
    assert sc["multiplicity"].sum() == counts["tuples"]
    oracle = read_schedule(src.schedule)
    decomposition = DecompositionTable(src.decomposition)
    for row in range(len(table)):
        t = int(sc["frame_index"][row])
        for d in parse_strides(sc["strides"][row]):
            assert sc["previous_index"][row] == oracle.level_index[t - d]
        assert sc["target_index"][row] == oracle.level_index[t]
    for row in (0, 5, len(table) - 1):
        t, prev = int(sc["frame_index"][row]), int(sc["previous_index"][row])
        relit = decomposition.relit_at([t], [LEVELS[prev]])[0]
        expected = policy_input(capture_linear(relit, SensorModel(), None), 16, 12)
        got = table.rows([row])["image"][0]
        np.testing.assert_allclose(got, expected, atol=2e-3)  # float16 storage


@given(st.lists(st.integers(0, 4), min_size=0, max_size=30))
def test_every_level_plan_shows_each_frame_once_under_each_level_with_the_oracle_label(idx):
    obs = every_level_plan(np.asarray(idx), 5)
    assert sorted((t, prev) for t, prev, _, _ in obs) == [(t, k) for t in range(len(idx))
                                                          for k in range(5)]
    assert all(target == idx[t] and strides == () for t, _, target, strides in obs)


def test_every_level_tuples_are_the_relit_frame_at_every_level_weighted_once(tmp_path):
    params = tiny_params(sensor_noise=False, observations="every_level")
    src = write_sequence(tmp_path, "a", frames=6)
    counts = write_tuples(tmp_path / "tuples.parquet", [src], params)
    assert counts["tuples"] == counts["observations"] == 6 * len(LEVELS)
    table = TupleTable(tmp_path / "tuples.parquet", params)
    sc = table.scalars()
    assert np.all(sc["multiplicity"] == 1)
    oracle = read_schedule(src.schedule)
    np.testing.assert_array_equal(sc["target_index"], oracle.level_index[sc["frame_index"]])
    # The previous level is independent of the target: every level once per frame.
    for t in range(6):
        assert sorted(sc["previous_index"][sc["frame_index"] == t]) == list(range(len(LEVELS)))
    decomposition = DecompositionTable(src.decomposition)
    for row in (0, 7, len(table) - 1):
        t, prev = int(sc["frame_index"][row]), int(sc["previous_index"][row])
        relit = decomposition.relit_at([t], [LEVELS[prev]])[0]
        expected = policy_input(capture_linear(relit, SensorModel(), None), 16, 12)
        np.testing.assert_allclose(table.rows([row])["image"][0], expected, atol=2e-3)


def test_sensor_noise_is_seeded(tmp_path):
    src = write_sequence(tmp_path, "a", frames=8)
    for name, seed in (("x", 0), ("y", 0), ("z", 1)):
        write_tuples(tmp_path / f"{name}.parquet", [src], tiny_params(seed=seed))
    img = {n: TupleTable(tmp_path / f"{n}.parquet").rows([3])["image"] for n in "xyz"}
    np.testing.assert_array_equal(img["x"], img["y"])
    assert not np.array_equal(img["x"], img["z"])


@given(st.floats(1.0, 200.0), st.floats(-0.2, 0.2), st.integers(6, 60))
def test_frame_rate_check_refuses_only_another_rate(rate, departure, frames):
    """Within 5 % of the rate the interval was derived for passes, beyond it is refused;
    a dropped frame does not move the median spacing."""
    period = 1e9 / (rate * (1 + departure))
    stamps = np.rint(np.arange(frames) * period).astype(np.int64)
    stamps = np.delete(stamps, frames // 2)  # one dropped frame
    if abs(departure) <= 0.049:  # the rate's departure (the hold's is 1 / (1 + d) - 1)
        check_frame_rate("x.parquet", stamps, rate, 10)
    elif abs(departure) > 0.051:
        with pytest.raises(InputError, match="x.parquet"):
            check_frame_rate("x.parquet", stamps, rate, 10)
    check_frame_rate("x.parquet", stamps, None, 10)  # no rate given: no check


@pytest.mark.parametrize(("rate", "expected"), [(10.0, 10), (20.0, 20), (30.0, 30), (15.0, 15),
                                              (9.6, 10), (None, 10)])
def test_a_replay_holds_for_the_same_time_at_any_frame_rate(rate, expected):
    stamps = np.arange(8) * (0 if rate is None else int(1e9 / rate))
    assert hold_for_recording("x", stamps, None if rate is None else 10.0, 10) == expected
    assert hold_for_recording("x", stamps, None, 10) == 10


def test_tuples_of_a_recording_at_another_rate_are_refused(tmp_path):
    fast = write_sequence(tmp_path, "fast", frames=12, period_ns=33_333_333)
    out = tmp_path / "tuples.parquet"
    with pytest.raises(InputError, match=r"fast_oracle.parquet.*30 Hz.*every 3 frames of 10 Hz"):
        write_tuples(out, [fast], tiny_params(), frame_rate_hz=10.0)
    assert not out.exists()
    write_tuples(out, [write_sequence(tmp_path, "a", frames=12)], tiny_params(),
                 frame_rate_hz=10.0)
    assert out.exists()


def test_schedule_of_another_length_is_refused_before_writing(tmp_path):
    a = write_sequence(tmp_path, "a", frames=10)
    t = np.arange(7)
    short = tmp_path / "short.parquet"
    write_schedule(short, Schedule("oracle", t, t * 10, np.zeros(7, np.int32), LEVELS))
    out = tmp_path / "tuples.parquet"
    with pytest.raises(InputError, match="7 frames"):
        write_tuples(out, [SequenceSource("a", a.decomposition, short)], tiny_params())
    assert not out.exists()


def test_schedule_for_other_levels_is_refused(tmp_path):
    src = write_sequence(tmp_path, "a", frames=10, levels=(0.0, 0.5, 1.0))
    with pytest.raises(InputError, match="level"):
        write_tuples(tmp_path / "t.parquet", [src], tiny_params())


def test_nan_in_decomposition_leaves_no_output(tmp_path):
    src = write_sequence(tmp_path, "a", frames=10, nan_frame=6)
    out = tmp_path / "tuples.parquet"
    with pytest.raises(InputError, match="frame 6"):
        write_tuples(out, [src], tiny_params())
    assert not out.exists() and not list(tmp_path.glob(".tuples*"))


def test_too_short_sequences_and_bad_files(tmp_path):
    src = write_sequence(tmp_path, "a", frames=2)
    with pytest.raises(InputError, match="no tuples"):
        write_tuples(tmp_path / "t.parquet", [src], tiny_params())
    (tmp_path / "junk.parquet").write_bytes(b"not parquet")
    with pytest.raises(InputError, match="Parquet"):
        read_schedule(tmp_path / "junk.parquet")
    with pytest.raises(InputError):
        TupleTable(src.decomposition)  # a decomposition is not a tuple table


def test_tuple_table_of_another_config_is_refused(tmp_path):
    src = write_sequence(tmp_path, "a", frames=8)
    write_tuples(tmp_path / "t.parquet", [src], tiny_params())
    with pytest.raises(InputError, match="asks for"):
        TupleTable(tmp_path / "t.parquet", tiny_params(input_width=20))


@settings(max_examples=20, deadline=None)
@given(st.integers(2, 50), st.integers(2, 50))
def test_policy_input_resizes_any_image_and_keeps_the_range(h, w):
    rng = np.random.default_rng(h * 100 + w)
    image = rng.uniform(0, 1.2, size=(h, w, 3)).astype(np.float32)
    out = policy_input(image, 16, 12)
    assert out.shape == (12, 16, 3) and out.dtype == np.float32
    assert out.min() >= 0.0 and out.max() <= 1.0


@pytest.mark.parametrize("image", [np.zeros((8, 8)), np.zeros((8, 8, 4)), np.zeros((8, 8, 1)),
                                   np.full((8, 8, 3), np.nan), np.zeros((8, 8, 3), np.uint8)])
def test_policy_input_refuses_unusable_images(image):
    with pytest.raises(ImageProblem):
        policy_input(image, 16, 12)


def test_tuples_carry_the_regret_of_the_decision_they_stand_for(tmp_path):
    """Each row's regret is the held-command regret from the light in force (the previous
    level) under the oracle's energy rebuilt from its score cache; 0 at its best level."""
    params = tiny_params(sensor_noise=False)
    src = write_sequence(tmp_path, "a", frames=14)
    scores, _ = write_oracle_with_scores(src)
    energy = oracle_energy(src.schedule, scores, src.decomposition, params.levels)
    write_tuples(tmp_path / "tuples.parquet", [src], params, energies={"a": energy})
    table = TupleTable(tmp_path / "tuples.parquet", params)
    assert table.has_regret
    sc = table.scalars()
    regret = np.concatenate([table.rows([r])["regret"] for r in range(len(table))])
    assert regret.shape == (len(table), len(LEVELS))
    for row in range(len(table)):
        t, prev = int(sc["frame_index"][row]), int(sc["previous_index"][row])
        start = t + params.actuation_delay
        if start >= 14:
            assert np.all(regret[row] == 0)  # the command never reaches the light
            continue
        expected = held_level_regret(energy.unary, energy.pairwise, start, prev,
                                     params.decision_interval)
        np.testing.assert_allclose(regret[row], expected, rtol=1e-6, atol=1e-6)
        assert regret[row].min() == 0


def test_oracle_energy_refuses_a_cache_that_is_not_the_schedules_input(tmp_path):
    src = write_sequence(tmp_path, "a", frames=14)
    scores, schedule = write_oracle_with_scores(src)
    from lightning_pipe.scores.cache import ScoreChunk, read_scores, write_scores

    good = read_scores(scores)  # same decomposition, other scores: the DP chooses otherwise
    write_scores(tmp_path / "flipped.npz", ScoreChunk(good.D[:, ::-1].copy(), good.M,
                                                      good.levels, 0, 14, good.meta))
    with pytest.raises(InputError, match="not its input"):
        oracle_energy(schedule, tmp_path / "flipped.npz", src.decomposition, LEVELS)
    other = write_sequence(tmp_path, "b", frames=14, seed=3, phase=1.5)
    other_scores, _ = write_oracle_with_scores(other, seed=5)
    with pytest.raises(InputError, match="different decomposition"):
        oracle_energy(schedule, other_scores, src.decomposition, LEVELS)
    plain = write_sequence(tmp_path, "c", frames=14)  # a schedule without the oracle's fields
    with pytest.raises(InputError, match="not an oracle schedule"):
        oracle_energy(plain.schedule, scores, src.decomposition, LEVELS)
    bad = ChainEnergy(np.zeros((13, len(LEVELS))), np.zeros((12, len(LEVELS), len(LEVELS))))
    with pytest.raises(InputError, match="oracle energy is"):
        write_tuples(tmp_path / "x.parquet", [src], tiny_params(), energies={"a": bad})
    assert not (tmp_path / "x.parquet").exists()
