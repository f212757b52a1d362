"""Scoring run directories, aggregating repeats, and the evaluate commands (vs evo_ape)."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError
from lightning_pipe.evaluation.aggregate import (
    eval_params,
    evaluate_condition,
    read_condition,
    spread,
)
from lightning_pipe.schedules import Schedule, write_schedule
from lightning_pipe.trajectory import write_tum

N = 60
T = 100.0 + 0.1 * np.arange(N)


def gt_poses() -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, N)
    xyz = np.stack([3 * np.cos(a), 2 * np.sin(a), 0.2 * np.sin(3 * a)], axis=1)
    quat = Rotation.from_euler("z", a.reshape(-1, 1)).as_quat().reshape(-1, 4)
    return np.concatenate([xyz, quat], axis=1)


def estimate(gt: np.ndarray, scale: float, noise: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    r = Rotation.from_euler("xyz", [0.3, -0.2, 1.0])
    xyz = scale * r.apply(gt[:, :3]) + np.array([1.0, 2.0, 3.0])
    xyz += noise * rng.standard_normal(xyz.shape)
    quat = (r * Rotation.from_quat(gt[:, 3:])).as_quat()
    return np.concatenate([xyz, quat], axis=1)


@pytest.fixture()
def files(tmp_path):
    gt = gt_poses()
    write_tum(tmp_path / "gt.tum", T, gt)
    levels = np.round(np.arange(11) * 0.1, 1)
    index = np.repeat([2, 8], N // 2)              # 0.2 then 0.8: mean 0.5
    sched = write_schedule(tmp_path / "sched.parquet", Schedule(
        "test", np.arange(N), np.rint(T * 1e9).astype(np.int64), index, levels))
    return tmp_path, gt, sched


def make_run(root: Path, name: str, states: list[str], est: np.ndarray | None, ok: bool = True,
             mode: str = "mono", light_mean: float | None = 0.5) -> Path:
    run = root / name
    run.mkdir()
    rows = ["frame_index,timestamp_s,state,tracked_points"]
    rows += [f"{i},{T[i]:.9f},{s},100" for i, s in enumerate(states)]
    (run / "states.csv").write_text("\n".join(rows) + "\n")
    tracked = [i for i, s in enumerate(states) if s == "OK"]
    if est is None:
        (run / "trajectory.tum").write_text("")
    else:
        write_tum(run / "trajectory.tum", T[tracked], est[tracked])
    (run / "status.json").write_text(json.dumps({
        "ok": ok, "reason": "finished" if ok else "crashed (SIGSEGV) after 10 of 60 frames",
        "mode": mode, "backend": "orbslam3", "repeat": int(name[-1]),
        "per_frame_states": True, "input": {"light_mean": light_mean}}))
    return run


def test_evaluate_agrees_with_evo_ape(tmp_path, files):
    root, gt, _ = files
    write_tum(root / "est.tum", T, estimate(gt, 0.4, 0.05, seed=1))
    env = {**os.environ, "HOME": str(tmp_path / "home")}     # evo CLI writes ~/.evo
    (tmp_path / "home").mkdir()
    evo_ape = Path(sys.executable).parent / "evo_ape"
    out = subprocess.run([str(evo_ape), "tum", str(root / "gt.tum"), str(root / "est.tum"),
                          "-as"], capture_output=True, text=True, env=env, check=True).stdout
    evo_rmse = float(re.search(r"rmse\s+([0-9.eE+-]+)", out).group(1))
    res = subprocess.run([sys.executable, "-m", "lightning_pipe.cli", "evaluate", "--gt",
                          str(root / "gt.tum"), "--est", str(root / "est.tum")],
                         capture_output=True, text=True, check=True)
    ours = json.loads(res.stdout)
    assert ours["ATE"] == pytest.approx(evo_rmse, rel=1e-4)
    assert 0 < ours["C"] <= 1 and ours["WRMSE"] == pytest.approx(ours["ATE"] / ours["C"] ** 2)


def test_condition_with_failed_and_partial_runs(files):
    root, gt, sched = files
    est = estimate(gt, 0.4, 0.01, seed=2)
    good = ["NOT_INITIALIZED"] * 3 + ["OK"] * (N - 3)
    half = ["NOT_INITIALIZED"] * 3 + ["OK"] * 27 + ["LOST"] + ["NOT_INITIALIZED"] * 29
    failed = ["NOT_INITIALIZED"] * 10
    runs = [make_run(root, "run0", good, est), make_run(root, "run1", failed, None, ok=False),
            make_run(root, "run2", half, est)]
    out = root / "eval" / "cond.json"
    assert main(["evaluate-condition", "--gt", str(root / "gt.tum"), "--runs",
                 *map(str, runs), "--schedule", str(sched), "--out", str(out)]) == 0
    text = out.read_text()
    assert "NaN" not in text and "Infinity" not in text          # strict JSON
    raw = json.loads(text)
    by_run = {Path(r["run"]).name: r for r in raw["runs"]}
    assert by_run["run0"]["C"] > 0.9 and by_run["run0"]["usable"]
    assert by_run["run1"]["C"] == 0.0 and by_run["run1"]["WRMSE"] is None
    assert not by_run["run1"]["run_ok"] and "SIGSEGV" in by_run["run1"]["reason"]
    assert 0.3 < by_run["run2"]["C"] < 0.6
    summary = raw["summary"]
    assert summary["C"]["median"] == pytest.approx(by_run["run2"]["C"])
    assert summary["C"]["min"] == 0.0 and summary["C"]["max"] == pytest.approx(by_run["run0"]["C"])
    assert summary["WRMSE"]["median"] == pytest.approx(by_run["run2"]["WRMSE"])
    assert summary["WRMSE"]["max"] is None and summary["WRMSE"]["n_infinite"] == 1
    assert summary["ATE"]["n"] == 2 and summary["ATE"]["n_undefined"] == 1
    assert raw["light_mean"] == pytest.approx(0.5) and raw["runs_failed"] == 1
    assert raw["power_w"] == pytest.approx(21.3636 * 0.5 + 9.5455)
    back = read_condition(out)
    assert back["summary"]["WRMSE"]["max"] == math.inf
    assert [r["WRMSE"] for r in back["runs"]][1] == math.inf
    assert math.isnan(back["runs"][1]["ATE"])


def test_min_run_drops_short_stretches(files):
    root, gt, sched = files
    est = estimate(gt, 1.0, 0.0, seed=3)
    flicker = (["OK"] * 5 + ["RECENTLY_LOST"]) * 10
    run = make_run(root, "run0", flicker, est)
    strict = evaluate_condition(root / "gt.tum", [run], sched, eval_params({"min_run": 10}))
    loose = evaluate_condition(root / "gt.tum", [run], sched, eval_params({"min_run": 5}))
    # Per-map scores count sustained stretches only; the headline (evo_ape -as protocol)
    # aligns the whole estimate whatever the states say.
    assert strict["runs"][0]["C_per_map"] == 0.0 and strict["runs"][0]["tracked_fraction"] == 0
    assert loose["runs"][0]["per_map"]["stretches"] == 10
    assert loose["runs"][0]["tracked_fraction"] == pytest.approx(50 / N)
    assert strict["runs"][0]["C"] == loose["runs"][0]["C"] > 0.9


def test_condition_input_checks(files):
    root, gt, sched = files
    est = estimate(gt, 1.0, 0.0, seed=4)
    ok = ["OK"] * N
    a = make_run(root, "run0", ok, est)
    b = make_run(root, "run1", ok, est, mode="stereo")
    c = make_run(root, "run2", ok, est, light_mean=0.9)
    out = root / "x.json"
    for runs in ([a, b], [c], [root / "missing0"]):
        assert main(["evaluate-condition", "--gt", str(root / "gt.tum"), "--runs",
                     *map(str, runs), "--schedule", str(sched), "--out", str(out)]) == 2
    assert main(["evaluate-condition", "--gt", str(root / "gt.tum"), "--runs", str(a),
                 "--schedule", str(sched), "--out", str(out), "--params",
                 '{"min_run": 0}']) == 2
    (root / "bad.tum").write_text("1.0 2.0 nan 0 0 0 0 1\n")
    assert main(["evaluate", "--gt", str(root / "bad.tum"), "--est", str(a / "trajectory.tum")]) == 2
    assert not out.exists()


def test_params_and_spread():
    assert eval_params({})["min_run"] == 10
    assert eval_params({"power": {"slope": 10}})["power"] == {"slope": 10.0, "intercept": 9.5455}
    for bad, key in (({"power": {"watts": 1}}, "evaluation.power.watts"),
                     ({"max_time_diff_s": -1}, "evaluation.max_time_diff_s"),
                     ({"other": 1}, "evaluation.other")):
        with pytest.raises(ConfigError) as info:
            eval_params(bad)
        assert info.value.key == key
    s = spread([1.0, math.inf, 3.0, None])
    assert s["median"] == 3.0 and s["max"] == math.inf and s["n_undefined"] == 1
    assert s["q25"] == 2.0 and s["q75"] == math.inf
    assert spread([2.0, 4.0])["median"] == 3.0
    assert spread([None])["median"] is None


def test_levels_from_a_frame_table_or_schedule(tmp_path, files):
    from lightning_pipe.evaluation.aggregate import read_levels
    from lightning_pipe.frames import frame_writer

    _, _, sched = files
    assert read_levels(sched).mean() == pytest.approx(0.5)
    table = tmp_path / "ref100.parquet"
    with frame_writer(table, 2, 2, {"intrinsics": {}}) as w:
        for i in range(3):
            w.append(frame_index=i, timestamp_ns=i, level=1.0, image=np.zeros((2, 2, 3)),
                     tx=0.0, ty=0.0, tz=0.0, qx=0.0, qy=0.0, qz=0.0, qw=1.0)
    assert np.allclose(read_levels(table), 1.0)
