"""Held-out evaluation: agreement with the oracle and the oracle's own energy of both schedules."""

import json

import numpy as np
import pytest
from test_policy_common import LEVELS, tiny_params

from lightning_pipe.cli import main
from lightning_pipe.errors import InputError
from lightning_pipe.oracle.dp import optimal_schedule
from lightning_pipe.oracle.energy import PowerModel, Weights, energy_terms
from lightning_pipe.policy.evaluate import evaluate_policy
from lightning_pipe.schedules import Schedule, write_schedule
from lightning_pipe.scores.cache import SCORES_FORMAT, ScoreChunk, write_scores

WEIGHTS = Weights(lambda_D=1.0, lambda_P=0.3, lambda_M=0.5, lambda_S=0.2)


def _setup(tmp_path, frames=25):
    rng = np.random.default_rng(0)
    k = len(LEVELS)
    D = rng.uniform(0, 1, (frames, k)).astype(np.float32)
    M = rng.uniform(0, 1, (frames - 1, k, k)).astype(np.float32)
    write_scores(tmp_path / "scores.npz", ScoreChunk(D, M, np.asarray(LEVELS, np.float32), 0,
                                                     frames, {"format": SCORES_FORMAT,
                                                              "input": {"frames": frames}}))
    unary, pairwise = energy_terms(D, M, np.asarray(LEVELS), WEIGHTS, PowerModel())
    best, _ = optimal_schedule(unary, pairwise)
    t = np.arange(frames)
    write_schedule(tmp_path / "oracle.parquet", Schedule("oracle", t, t * 10, best, LEVELS))
    policy = best.copy()
    policy[::4] = (policy[::4] + 1) % k
    write_schedule(tmp_path / "ilc.parquet", Schedule("ilc", t, t * 10, policy, LEVELS))
    return best, policy


def test_policy_energy_is_never_below_the_oracle(tmp_path):
    best, policy = _setup(tmp_path)
    report = evaluate_policy(tiny_params(), tmp_path / "ilc.parquet", tmp_path / "oracle.parquet",
                             tmp_path / "scores.npz", WEIGHTS, PowerModel())
    assert np.isclose(report["agreement"]["accuracy"], np.mean(best == policy))
    assert report["energy"]["ratio"] > 1.0 and report["energy"]["excess"] > 0
    same = evaluate_policy(tiny_params(), tmp_path / "oracle.parquet",
                           tmp_path / "oracle.parquet", tmp_path / "scores.npz", WEIGHTS,
                           PowerModel())
    assert same["energy"]["ratio"] == 1.0 and same["agreement"]["accuracy"] == 1.0


def test_mismatched_inputs_are_refused(tmp_path):
    _setup(tmp_path)
    t = np.arange(10)
    write_schedule(tmp_path / "short.parquet", Schedule("ilc", t, t, np.zeros(10, int), LEVELS))
    with pytest.raises(InputError, match="10 frames"):
        evaluate_policy(tiny_params(), tmp_path / "short.parquet", tmp_path / "oracle.parquet",
                        tmp_path / "scores.npz", WEIGHTS, PowerModel())
    (tmp_path / "other").mkdir()
    _setup(tmp_path / "other", frames=12)
    with pytest.raises(InputError, match="frames"):
        evaluate_policy(tiny_params(), tmp_path / "ilc.parquet", tmp_path / "oracle.parquet",
                        tmp_path / "other" / "scores.npz", WEIGHTS, PowerModel())


def test_command_line_writes_json(tmp_path):
    _setup(tmp_path)
    out = tmp_path / "eval.json"
    args = ["policy-evaluate", "--policy-schedule", str(tmp_path / "ilc.parquet"),
            "--oracle-schedule", str(tmp_path / "oracle.parquet"),
            "--scores", str(tmp_path / "scores.npz"),
            "--weights-json", json.dumps(WEIGHTS.to_json()), "--out", str(out),
            "--params", json.dumps(tiny_params().to_json())]
    assert main(args) == 0
    report = json.loads(out.read_text())
    assert set(report) >= {"agreement", "energy", "light"}
    bad = args[:args.index("--weights-json") + 1] + ['{"lambda_D": 1}'] + args[args.index("--out"):]
    bad[bad.index("--out") + 1] = str(tmp_path / "bad.json")
    assert main(bad) == 2 and not (tmp_path / "bad.json").exists()


def test_teacher_forced_accuracy_covers_every_stride_tuple(tmp_path):
    import torch
    from test_policy_common import TINY_CLID, write_sequence

    from lightning_pipe.clid.model import CLIDEncoder
    from lightning_pipe.policy.checkpoint import policy_config, save_policy
    from lightning_pipe.policy.data import write_tuples
    from lightning_pipe.policy.evaluate import teacher_forced
    from lightning_pipe.policy.model import IlluminationPolicy

    params = tiny_params()
    counts = write_tuples(tmp_path / "t.parquet", [write_sequence(tmp_path, "h", 15)], params)
    torch.manual_seed(0)
    model = IlluminationPolicy(CLIDEncoder(TINY_CLID), params.num_levels, params.hidden, 0.0)
    save_policy(tmp_path / "p.pt", model.eval(), policy_config(params, TINY_CLID), {})
    result = teacher_forced(tmp_path / "t.parquet", tmp_path / "p.pt", params)
    assert result["tuples"] == counts["tuples"]
    assert set(result["by_stride"]) == {"2", "3"} and 0.0 <= result["all"] <= 1.0
    # every_level tuples carry no stride: each row counts once, overall only (not NaN).
    params = tiny_params(observations="every_level")
    counts = write_tuples(tmp_path / "e.parquet", [write_sequence(tmp_path, "e", 6)], params)
    result = teacher_forced(tmp_path / "e.parquet", tmp_path / "p.pt", params)
    assert result["tuples"] == counts["observations"] == 6 * params.num_levels
    assert result["by_stride"] == {} and 0.0 <= result["all"] <= 1.0
