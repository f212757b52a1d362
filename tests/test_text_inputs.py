"""Text inputs that cannot be used give one line naming the file, not a traceback.

Not UTF-8 (a binary or corrupted file where text is expected), a weights file with a key
that is not a weight or a key given twice, a run's status.json whose ``ok`` is not a
boolean or whose ``mode`` is unknown, and a TUM pose whose quaternion is not unit length.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.evaluation.aggregate import (
    eval_params,
    read_condition,
    read_states,
    score_run,
)
from lightning_pipe.oracle.energy import Weights, read_weights_file
from lightning_pipe.oracle.solve import read_calibration
from lightning_pipe.policy.online import read_trace
from lightning_pipe.schedules import Schedule, write_schedule
from lightning_pipe.trajectory import read_tum
from lightning_pipe.tuning.cli import _study_of

# Not UTF-8: 0x97 cannot start a character, 0xff never occurs in UTF-8.
GARBAGE = b"\x97\xff\x00\x8b binary \xfe\xfe\n"
WEIGHTS = {"lambda_D": 1.0, "lambda_P": 0.5, "lambda_M": 1.0, "lambda_S": 0.2}
N = 20
T = 100.0 + 0.1 * np.arange(N)


def _tum(path: Path, quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
         bad_row: int | None = None) -> Path:
    lines = []
    for i, t in enumerate(T):
        q = quat if i == bad_row or bad_row is None else (0.0, 0.0, 0.0, 1.0)
        lines.append(f"{t:.9f} {np.cos(i)} {np.sin(i)} {0.1 * i} " + " ".join(map(str, q)))
    path.write_text("\n".join(lines) + "\n")
    return path


def _error_lines(err: str, command: str) -> list[str]:
    assert "Traceback" not in err
    return [ln for ln in err.splitlines() if ln.startswith(f"lightning-pipe {command}: error:")]


def _run_cli(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    lines = _error_lines(captured.err, argv[0])
    assert len(lines) == 1, captured.err
    return code, lines[0], captured.out


# ------------------------------------------------------------------ not UTF-8


# (reader, file name, what comes before the bad bytes, words the error must hold)
NOT_UTF8 = [
    (read_tum, "gt.tum", b"", "UTF-8"),
    (read_weights_file, "w.json", b"", "UTF-8"),
    (read_weights_file, "w.yaml", b"", "UTF-8"),
    (read_calibration, "cal.json", b"", "not a readable calibration file"),
    (read_states, "states.csv", b"frame_index,timestamp_s,state\n0,1.0,OK\n", "UTF-8"),
    (read_condition, "cond.json", b"", ""),
    (read_trace, "trace.csv", b"", "UTF-8"),
]


@pytest.mark.parametrize(("reader", "name", "head", "words"), NOT_UTF8)
def test_a_text_input_that_is_not_utf8_is_one_line_naming_it(tmp_path, reader, name, head,
                                                              words):
    path = tmp_path / name
    path.write_bytes(head + GARBAGE)
    with pytest.raises(InputError) as info:
        reader(path)
    assert info.value.path == str(path) and words in info.value.problem
    assert "\n" not in str(info.value)


def test_evaluate_cli_with_binary_ground_truth(tmp_path, capsys):
    gt = tmp_path / "gt.tum"
    gt.write_bytes(GARBAGE)
    est = _tum(tmp_path / "est.tum")
    code, line, out = _run_cli(capsys, ["evaluate", "--gt", str(gt), "--est", str(est)])
    assert code == 2 and line.startswith(f"lightning-pipe evaluate: error: {gt}: ")
    assert "UTF-8" in line and out == ""


def test_a_condition_file_that_is_not_an_object_is_refused(tmp_path):
    path = tmp_path / "cond.json"
    path.write_text("[1, 2]\n")
    with pytest.raises(InputError, match="not a condition file") as info:
        read_condition(path)
    assert info.value.path == str(path)


def test_a_level_trace_with_a_short_row_is_refused(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("frame_index,timestamp_ns,time_s,level,level_index,decided\n"
                    "0,0,0.0,0.5,5,1\n1,100\n")
    with pytest.raises(InputError, match="not a number") as info:
        read_trace(path)
    assert info.value.path == str(path)


@pytest.mark.parametrize("content", [GARBAGE, b"[1]\n", b'{"storage": 3, "study": "s"}\n'])
def test_study_file_unusable(tmp_path, content):
    path = tmp_path / "study.json"
    path.write_bytes(content)
    args = argparse.Namespace(study_file=str(path), storage=None, study=None)
    with pytest.raises(InputError, match="not a study file written by tune-init") as info:
        _study_of(args)
    assert info.value.path == str(path)


def test_tune_best_cli_with_binary_study_file(tmp_path, capsys):
    study = tmp_path / "study.json"
    study.write_bytes(GARBAGE)
    out = tmp_path / "best.yaml"
    code, line, _ = _run_cli(capsys, ["tune-best", "--study-file", str(study),
                                      "--out", str(out)])
    assert code == 2 and line.startswith(f"lightning-pipe tune-best: error: {study}: ")
    assert not out.exists()


# ------------------------------------------------------------------ weights files


def test_weights_unknown_key_is_refused():
    with pytest.raises(ConfigError) as info:
        Weights.from_mapping({**WEIGHTS, "lambda_X": 1})
    assert info.value.key == "weights.lambda_X" and "unknown key" in info.value.problem
    nested = {"weights": {**WEIGHTS, "lambda_X": 1}, "objective": 0.3}
    with pytest.raises(ConfigError, match="lambda_X"):
        Weights.from_mapping(nested)
    # Beside a nested block, a tuned file's other keys (objective, trials, ...) are fine.
    assert Weights.from_mapping({"weights": WEIGHTS, "objective": 0.3}).lambda_S == 0.2


@pytest.mark.parametrize("name", ["w.yaml", "w.json"])
def test_weights_file_unknown_key_names_file_and_key(tmp_path, name):
    path = tmp_path / name
    data = {**WEIGHTS, "lambda_X": 3}
    path.write_text(json.dumps(data) if name.endswith(".json") else
                    "".join(f"{k}: {v}\n" for k, v in data.items()))
    with pytest.raises(InputError) as info:
        read_weights_file(path)
    assert info.value.path == str(path) and info.value.problem.startswith("lambda_X: unknown key")


def test_weights_file_command_refuses_unknown_key(tmp_path, capsys):
    out = tmp_path / "weights.yaml"
    code, line, _ = _run_cli(capsys, ["weights-file", "--weights",
                                      json.dumps({**WEIGHTS, "lambda_X": 1}), "--out", str(out)])
    assert code == 2 and "lambda_X" in line and "unknown key" in line
    assert not out.exists()


def test_weights_file_duplicate_key(tmp_path):
    yaml_path = tmp_path / "w.yaml"
    yaml_path.write_text("lambda_D: 1\nlambda_D: 2\nlambda_P: 0.5\nlambda_M: 1\nlambda_S: 0.2\n")
    with pytest.raises(InputError) as info:
        read_weights_file(yaml_path)
    assert info.value.path == str(yaml_path)
    assert "'lambda_D' twice" in info.value.problem and "line 2" in info.value.problem
    json_path = tmp_path / "w.json"
    json_path.write_text('{"lambda_D": 1, "lambda_D": 2, "lambda_P": 0.5, "lambda_M": 1, '
                         '"lambda_S": 0.2}')
    with pytest.raises(InputError, match="'lambda_D' given twice") as info:
        read_weights_file(json_path)
    assert info.value.path == str(json_path)


def test_weights_file_yaml_merge_key_is_not_a_duplicate(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text("base: &b {lambda_D: 1, lambda_P: 0.5, lambda_M: 1, lambda_S: 0.2}\n"
                    "weights:\n  <<: *b\n  lambda_D: 2\n")
    assert read_weights_file(path).lambda_D == 2.0


def test_weights_file_yaml_syntax_error_is_one_line(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text("lambda_D: [1\n")
    with pytest.raises(InputError) as info:
        read_weights_file(path)
    assert info.value.path == str(path) and "\n" not in str(info.value)
    assert "line 2, column 1" in info.value.problem


# ------------------------------------------------------------------ status.json of a run


@pytest.fixture()
def condition(tmp_path):
    gt = _tum(tmp_path / "gt.tum")
    sched = write_schedule(tmp_path / "sched.parquet", Schedule(
        "test", np.arange(N), np.rint(T * 1e9).astype(np.int64), np.full(N, 5),
        np.round(np.arange(11) * 0.1, 1)))
    return tmp_path, gt, sched


def _run_dir(root: Path, status: bytes | dict, states: bytes | None = None,
             trajectory: bytes | None = None) -> Path:
    run = root / "run0"
    run.mkdir()
    (run / "status.json").write_bytes(status if isinstance(status, bytes)
                                      else json.dumps(status).encode())
    rows = ["frame_index,timestamp_s,state"] + [f"{i},{t:.9f},OK" for i, t in enumerate(T)]
    (run / "states.csv").write_bytes(states if states is not None
                                     else ("\n".join(rows) + "\n").encode())
    if trajectory is None:
        _tum(run / "trajectory.tum")
    else:
        (run / "trajectory.tum").write_bytes(trajectory)
    return run


GOOD_STATUS = {"ok": True, "mode": "mono", "reason": "finished", "repeat": 0,
               "per_frame_states": True}


@pytest.mark.parametrize(("status", "names", "problem"), [
    ({**GOOD_STATUS, "ok": "no"}, "status.json", "'ok' must be true or false"),
    ({**GOOD_STATUS, "ok": 1}, "status.json", "'ok' must be true or false"),
    ({**GOOD_STATUS, "mode": "quad"}, "status.json", "'mode' must be 'mono' or 'stereo'"),
    ([1], "status.json", "must be a JSON object"),
    (GARBAGE, "status.json", "not valid JSON"),
])
def test_status_json_refused(condition, status, names, problem):
    root, gt, _ = condition
    run = _run_dir(root, status)
    with pytest.raises(InputError) as info:
        score_run(run, gt, eval_params({}))
    assert info.value.path == str(run / names) and problem in info.value.problem


def test_good_status_still_scores(condition):
    root, gt, _ = condition
    assert score_run(_run_dir(root, GOOD_STATUS), gt, eval_params({}))["run_ok"] is True


@pytest.mark.parametrize(("kind", "bad"), [
    ("status", "status.json"), ("states", "states.csv"), ("trajectory", "trajectory.tum"),
    ("ok", "status.json"), ("mode", "status.json")])
def test_evaluate_condition_cli_one_line_and_no_output(condition, capsys, kind, bad):
    root, gt, sched = condition
    run = _run_dir(root,
                   GARBAGE if kind == "status" else
                   {**GOOD_STATUS, "ok": "no"} if kind == "ok" else
                   {**GOOD_STATUS, "mode": "quad"} if kind == "mode" else GOOD_STATUS,
                   states=GARBAGE if kind == "states" else None,
                   trajectory=GARBAGE if kind == "trajectory" else None)
    out = root / "eval" / "cond.json"
    code, line, _ = _run_cli(capsys, ["evaluate-condition", "--gt", str(gt), "--runs", str(run),
                                      "--schedule", str(sched), "--out", str(out)])
    assert code == 2
    assert line.startswith(f"lightning-pipe evaluate-condition: error: {run / bad}: ")
    assert not out.exists()


# ------------------------------------------------------------------ TUM quaternions


@pytest.mark.parametrize("quat", [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0),
                                  (0.5, 0.5, 0.5, 0.4)])
def test_tum_non_unit_quaternion_names_file_and_line(tmp_path, quat):
    path = _tum(tmp_path / "est.tum", quat, bad_row=3)
    with pytest.raises(InputError) as info:
        read_tum(path)
    assert info.value.path == str(path)
    assert info.value.problem.startswith("line 4: quaternion") and "unit length" in \
        info.value.problem


def test_tum_nearly_unit_quaternion_is_kept_as_written(tmp_path):
    # TUM's own files round quaternions to 4 decimals: their norm is 1 to about 1e-4.
    path = _tum(tmp_path / "gt.tum", (0.0, 0.7071, 0.0, 0.7071))
    _, poses = read_tum(path)
    np.testing.assert_array_equal(poses[:, 3:], np.tile([0.0, 0.7071, 0.0, 0.7071], (N, 1)))


def test_evaluate_cli_with_zero_quaternion(tmp_path, capsys):
    gt = _tum(tmp_path / "gt.tum")
    est = _tum(tmp_path / "est.tum", (0.0, 0.0, 0.0, 0.0))
    code, line, out = _run_cli(capsys, ["evaluate", "--gt", str(gt), "--est", str(est)])
    assert code == 2 and line == (f"lightning-pipe evaluate: error: {est}: line 1: quaternion "
                                  f"(qx qy qz qw) has norm 0, not unit length")
    assert out == ""
