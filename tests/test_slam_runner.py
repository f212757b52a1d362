"""SLAM runs: child-process failures become failed runs; external adapter; ORB-SLAM3 smoke."""

from __future__ import annotations

import json
import sys
import textwrap
import time

import numpy as np
import pytest
from fixtures.slam import Corridor, pose_to_tum

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.evaluation.aggregate import eval_params, score_run
from lightning_pipe.oracle.baselines import constant_schedule
from lightning_pipe.relight import decomposition_writer
from lightning_pipe.schedules import write_schedule
from lightning_pipe.slam import runner
from lightning_pipe.slam.process import run_with_timeout
from lightning_pipe.slam.settings import slam_params
from lightning_pipe.slam.sources import open_source
from lightning_pipe.trajectory import read_tum

PY = sys.executable


def write_condition(tmp_path, n, corridor, stereo=False):
    """A decomposition table of the corridor, a constant schedule and ground truth."""
    stamps = 1_000_000_000 + np.arange(n, dtype=np.int64) * 100_000_000
    meta = {"intrinsics": corridor.intrinsics, "baseline_m": corridor.baseline_m,
            "light_colour": [1.0, 1.0, 1.0]}
    dec = tmp_path / "dec.parquet"
    rights = corridor.frames(n, right=True) if stereo else None
    with decomposition_writer(dec, corridor.height, corridor.width, meta, stereo=stereo) as w:
        for i, (_, ambient, light) in enumerate(corridor.frames(n)):
            extra = {}
            if stereo:
                _, ar, lr = next(rights)
                extra = {"ambient_right": ar, "light_right": lr}
            w.append(frame_index=i, timestamp_ns=stamps[i], ambient=ambient, light=light, **extra)
    sched = write_schedule(tmp_path / "sched.parquet", constant_schedule(
        0.5, np.round(np.arange(11) * 0.1, 1), np.arange(n), stamps))
    gt = tmp_path / "gt.tum"
    gt.write_text("".join(f"{t * 1e-9:.9f} " + " ".join(f"{v:.9f}" for v in pose_to_tum(p))
                          + "\n" for t, p in zip(stamps, corridor.poses(n), strict=True)))
    return dec, sched, gt


TINY = Corridor(width=32, height=24, focal=24.0)


# --- the child process ------------------------------------------------------------------

def test_timeout_kills_the_whole_group(tmp_path):
    marker = tmp_path / "grandchild.txt"
    child = tmp_path / "child.py"
    child.write_text(textwrap.dedent(f"""
        import subprocess, sys, time
        subprocess.Popen([sys.executable, "-c",
                          "import time; time.sleep(1); open({str(marker)!r}, 'w').write('x')"])
        time.sleep(60)
    """))
    began = time.perf_counter()
    outcome = run_with_timeout([PY, str(child)], tmp_path / "log.txt", timeout_s=0.5)
    assert outcome.timed_out and not outcome.ok and "timed out" in outcome.describe()
    assert time.perf_counter() - began < 10
    time.sleep(1.5)
    assert not marker.exists()      # the grandchild went down with the group


@pytest.mark.parametrize("code, reason", [
    ("import os, signal; os.kill(os.getpid(), signal.SIGSEGV)", "crashed (SIGSEGV)"),
    ("import os; os.abort()", "crashed (SIGABRT)"),
    ("raise SystemExit(255)", "exited with status 255"),
])
def test_crashes_are_described(tmp_path, code, reason):
    outcome = run_with_timeout([PY, "-c", code], tmp_path / "log.txt", timeout_s=20)
    assert not outcome.ok and outcome.describe() == reason


def test_worker_crash_is_a_failed_run_with_partial_results(tmp_path, monkeypatch):
    """A worker that writes two frames, half a third, then segfaults."""
    fake = tmp_path / "crash.py"
    fake.write_text(textwrap.dedent("""
        import json, os, signal, sys
        job = json.load(open(sys.argv[1]))
        with open(job["states"], "w") as f:
            f.write("frame_index,timestamp_s,state,tracked_points\\n0,1.0,OK,50\\n"
                    "1,1.1,OK,40\\n2,1.2,O")
        with open(job["trajectory"], "w") as f:
            f.write("1.0 0 0 0 0 0 0 1\\n1.1 0 0 0.1 0 0 0 1\\n1.2 0 0")
        print("about to crash", flush=True)
        os.kill(os.getpid(), signal.SIGSEGV)
    """))
    monkeypatch.setattr(runner, "WORKER_ARGV", (PY, str(fake)))
    dec, sched, gt = write_condition(tmp_path, 4, TINY)
    vocab = tmp_path / "voc.txt"
    vocab.write_text("10 5 0 0\n0 1 " + "0 " * 32 + "0")
    out = tmp_path / "run0"
    status = runner.run_slam(open_source(decomposition=dec, schedule=sched), out,
                             slam_params({}), repeat=2, vocab=vocab)
    assert not status["ok"] and status["reason"].startswith("crashed (SIGSEGV) after 2 of 4")
    assert status["repeat"] == 2 and status["capture_noise_seed"] == slam_params({})["seed"]
    assert json.loads((out / "status.json").read_text()) == status
    assert (out / "states.csv").read_text().endswith("1,1.1,OK,40\n")
    t, _ = read_tum(out / "trajectory.tum")
    assert len(t) == 2
    assert "about to crash" in status["log_tail"]
    assert not (out / runner.WORK_DIR).exists()
    assert sorted(p.name for p in out.iterdir()) == [
        "backend.log", "orbslam3.yaml", "states.csv", "status.json", "trajectory.tum"]


def test_repeats_in_one_process_fail_only_where_the_engine_died(tmp_path, monkeypatch):
    """One engine process for three repeats: the first finishes, the second crashes after
    two frames, the third never starts there and runs in a fresh process."""
    fake = tmp_path / "repeats.py"
    fake.write_text(textwrap.dedent("""
        import json, os, signal, sys
        job = json.load(open(sys.argv[1]))
        outputs = job.get("repeats") or [job]
        header = "frame_index,timestamp_s,state,tracked_points\\n"
        for position, out in enumerate(outputs):
            rows = ["%d,%.1f,OK,50\\n" % (i, 1.0 + 0.1 * i) for i in range(4)]
            if len(outputs) > 1 and position == 1:
                open(out["states"], "w").write(header + "".join(rows[:2]))
                open(out["trajectory"], "w").write("1.0 0 0 0 0 0 0 1\\n")
                os.kill(os.getpid(), signal.SIGSEGV)
            open(out["states"], "w").write(header + "".join(rows))
            open(out["trajectory"], "w").write(
                "".join("%.1f 0 0 %.1f 0 0 0 1\\n" % (1.0 + 0.1 * i, 0.1 * i) for i in range(4)))
            json.dump({"position": position, "loop_s": 0.1}, open(out["done"], "w"))
        os._exit(0)
    """))
    monkeypatch.setattr(runner, "WORKER_ARGV", (PY, str(fake)))
    dec, sched, _ = write_condition(tmp_path, 4, TINY)
    vocab = tmp_path / "voc.txt"
    vocab.write_text("10 5 0 0\n0 1 " + "0 " * 32 + "0")
    outs = [tmp_path / f"run{r}" for r in (3, 4, 5)]
    statuses = runner.run_slam_repeats(open_source(decomposition=dec, schedule=sched), outs,
                                       slam_params({}), [3, 4, 5], vocab=vocab)
    assert [s["ok"] for s in statuses] == [True, False, True]
    assert [s["repeat"] for s in statuses] == [3, 4, 5]
    assert len({s["capture_noise_seed"] for s in statuses}) == 1  # the same frames
    assert statuses[1]["reason"].startswith("crashed (SIGSEGV) after 2 of 4")
    assert [s["engine_attempt"] for s in statuses] == [0, 0, 1]
    assert statuses[0]["one_process"] == {"repeats": 3, "position": 0}
    assert "one_process" not in statuses[2]   # alone in its process
    for out, status in zip(outs, statuses, strict=True):
        assert json.loads((out / "status.json").read_text()) == status
        assert sorted(p.name for p in out.iterdir()) == [
            "backend.log", "orbslam3.yaml", "states.csv", "status.json", "trajectory.tum"]
        assert status["frames_fed"] == (2 if out.name == "run4" else 4)
    assert len(read_tum(outs[0] / "trajectory.tum")[0]) == 4
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # no temporaries left


def test_a_process_that_stops_making_progress_is_killed_as_stalled(tmp_path):
    """Progress (a file growing) keeps a process alive; none for stall_s kills it at once,
    long before its timeout."""
    grows = tmp_path / "grows.txt"
    working = run_with_timeout(
        [PY, "-c", "import time\nfor i in range(8):\n"
                   f"    open({str(grows)!r}, 'a').write('x'); time.sleep(0.5)"],
        tmp_path / "a.log", timeout_s=30, progress=lambda: grows.stat().st_size
        if grows.exists() else -1, stall_s=2.0)
    assert working.ok and working.stalled_s is None
    began = time.perf_counter()
    hung = run_with_timeout([PY, "-c", "import time; time.sleep(60)"], tmp_path / "b.log",
                            timeout_s=60, progress=lambda: 0, stall_s=1.5)
    assert hung.timed_out and hung.stalled_s is not None and hung.stalled_s >= 1.5
    assert time.perf_counter() - began < 10 and "stalled" in hung.describe()


def test_a_repeat_the_engine_hung_on_runs_once_more_in_a_fresh_process(tmp_path, monkeypatch):
    """The engine hangs at the start of the second repeat (as ORB-SLAM3 once did after a
    reset): that repeat is run again, and counts as the run of the fresh process, not as a
    lost one. A repeat that hangs twice is a failed run."""
    fake = tmp_path / "hang.py"
    marker = tmp_path / "hung_once"
    fake.write_text(textwrap.dedent(f"""
        import json, os, sys, time
        job = json.load(open(sys.argv[1]))
        outputs = job.get("repeats") or [job]
        header = "frame_index,timestamp_s,state,tracked_points\\n"
        always = os.environ.get("HANG_ALWAYS") == "1"
        for position, out in enumerate(outputs):
            second = os.path.basename(os.path.dirname(out["states"])).startswith((".run1.", ".again1."))
            if second and (always or not os.path.exists({str(marker)!r})):
                open({str(marker)!r}, "w").write("x")
                time.sleep(60)
            rows = ["%d,%.1f,OK,50\\n" % (i, 1.0 + 0.1 * i) for i in range(4)]
            open(out["states"], "w").write(header + "".join(rows))
            open(out["trajectory"], "w").write(
                "".join("%.1f 0 0 %.1f 0 0 0 1\\n" % (1.0 + 0.1 * i, 0.1 * i) for i in range(4)))
            json.dump({{"position": position, "loop_s": 0.1}}, open(out["done"], "w"))
        os._exit(0)
    """))
    monkeypatch.setattr(runner, "WORKER_ARGV", (PY, str(fake)))
    dec, sched, _ = write_condition(tmp_path, 4, TINY)
    vocab = tmp_path / "voc.txt"
    vocab.write_text("10 5 0 0\n0 1 " + "0 " * 32 + "0")
    params = slam_params({"stall_s": 1.5})
    outs = [tmp_path / f"run{r}" for r in range(3)]
    statuses = runner.run_slam_repeats(open_source(decomposition=dec, schedule=sched), outs,
                                       params, [0, 1, 2], vocab=vocab)
    assert [s["ok"] for s in statuses] == [True, True, True]
    assert statuses[1]["stalled_before"] is True and "stalled_before" not in statuses[0]
    assert [s["engine_attempt"] for s in statuses] == [0, 1, 1]
    assert statuses[1]["frames_fed"] == 4
    monkeypatch.setenv("HANG_ALWAYS", "1")
    again = [tmp_path / f"again{r}" for r in range(2)]
    statuses = runner.run_slam_repeats(open_source(decomposition=dec, schedule=sched), again,
                                       params, [0, 1], vocab=vocab)
    assert [s["ok"] for s in statuses] == [True, False]
    assert statuses[1]["reason"].startswith("stalled")


def test_bad_inputs_write_nothing(tmp_path):
    dec, sched, _ = write_condition(tmp_path, 3, TINY)
    source = open_source(decomposition=dec, schedule=sched)
    out = tmp_path / "run0"
    with pytest.raises(InputError, match="stereo"):
        runner.run_slam(source, out, slam_params({"mode": "stereo"}), vocab=tmp_path / "v")
    with pytest.raises(ConfigError, match="vocabulary"):
        runner.run_slam(source, out, slam_params({}))
    with pytest.raises(InputError, match="vocabulary file does not exist"):
        runner.run_slam(source, out, slam_params({}), vocab=tmp_path / "missing.txt")
    assert not out.exists()
    assert main(["slam-run", "--decomposition", str(dec), "--out", str(out)]) == 2
    assert main(["slam-run", "--decomposition", str(dec), "--schedule", str(sched),
                 "--out", str(out), "--params", "[1]"]) == 2
    assert not out.exists()


# --- external engine adapter --------------------------------------------------------------

FAKE_ENGINE = textwrap.dedent("""
    # A stand-in for MASt3R-SLAM: read the folder, write logs/<name>.txt, keyframes only,
    # timestamps = image position / 30 (what MASt3R-SLAM does for an image folder).
    import pathlib, sys, time, yaml
    folder, calib, mode = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3]
    assert yaml.safe_load(open(calib))["calibration"][0] > 0
    if mode == "hang":
        time.sleep(60)
    if mode == "nothing":
        sys.exit(0)
    images = sorted(folder.glob("*.png"))
    out = pathlib.Path("logs") / f"{folder.name}.txt"
    out.parent.mkdir(exist_ok=True)
    with open(out, "w") as f:
        for i in range(0, len(images), 2):
            f.write(f"{i / 30.0} {0.1 * i} {0.02 * i * i} {0.01 * (i % 3)} 0 0 0 1\\n")
""")


@pytest.mark.parametrize("mode, ok, reason", [
    ("fine", True, "finished"),
    ("nothing", False, "wrote no trajectory"),
    ("hang", False, "timed out"),
])
def test_external_adapter(tmp_path, mode, ok, reason):
    engine_dir = tmp_path / "engine"
    engine_dir.mkdir()
    (engine_dir / "main.py").write_text(FAKE_ENGINE)
    dec, sched, gt = write_condition(tmp_path, 6, TINY)
    params = {"backend": "external", "timeout_s": 1.0 if mode == "hang" else 30.0, "external": {
        "command": f"{PY} main.py {{images}} {{calib}} {mode}", "cwd": str(engine_dir),
        "trajectory": "logs/{name}.txt", "timestamps": "index_fps", "fps": 30.0}}
    out = tmp_path / "run0"
    assert main(["slam-run", "--decomposition", str(dec), "--schedule", str(sched),
                 "--out", str(out), "--params", json.dumps(params)]) == 0
    status = json.loads((out / "status.json").read_text())
    assert status["ok"] is ok and reason in status["reason"]
    assert status["per_frame_states"] is False
    assert not (out / runner.WORK_DIR).exists()
    states = (out / "states.csv").read_text().splitlines()
    assert len(states) == 7
    t, poses = read_tum(out / "trajectory.tum")
    if ok:
        # Poses come back on the frames' own clock, for the frames the engine reported.
        assert np.allclose(t, 1.0 + 0.1 * np.array([0, 2, 4]))
        assert np.allclose(poses[:, 0], [0.0, 0.2, 0.4])
        assert states[1].split(",")[2] == "EXTERNAL_POSE"
        assert states[2].split(",")[2] == "EXTERNAL_NO_POSE"
        assert (out / "backend_trajectory.txt").exists()
        assert not list((engine_dir / "logs").glob("*.txt"))   # moved into the run
        metrics = score_run(out, gt, eval_params({}))
        assert metrics["usable"] and metrics["groups"] == 1
    else:
        assert len(t) == 0


def test_external_bad_placeholder(tmp_path):
    dec, sched, _ = write_condition(tmp_path, 3, TINY)
    params = slam_params({"backend": "external", "external": {
        "command": "engine {imgs}", "trajectory": "x.txt"}})
    with pytest.raises(ConfigError, match="placeholder"):
        runner.run_slam(open_source(decomposition=dec, schedule=sched), tmp_path / "r", params)
    assert not (tmp_path / "r").exists()


# --- the real engine --------------------------------------------------------------------

@pytest.fixture(scope="module")
def corridor_condition(tmp_path_factory):
    from lightning_pipe.imaging import linear_to_gray8
    from lightning_pipe.slam.vocabulary import descriptors_of_frames, train_vocabulary

    tmp = tmp_path_factory.mktemp("orbslam3")
    corridor = Corridor()      # 320 x 240: ORB-SLAM3 needs >500 keypoints to start stereo
    dec, sched, gt = write_condition(tmp, 50, corridor, stereo=True)
    images = [linear_to_gray8(np.clip(a + 0.5 * lt, 0, 1))
              for _, a, lt in corridor.frames(50)][::2]
    # A real-sized tree (k=10, L=5, trained like slam-vocab with FAST threshold 8). With
    # k=4, L=2 every word is in every frame, its IDF weight is 0 and DBoW2 drops zero-weight
    # words, so bag-of-words matching finds nothing; k=8-10, L=3-4 lost track after ~20
    # frames here.
    vocab = train_vocabulary(descriptors_of_frames(images, fast_threshold=8), 10, 5, seed=0)
    vocab.write(tmp / "voc.txt")
    return tmp, dec, sched, gt, tmp / "voc.txt"


@pytest.mark.slow
@pytest.mark.parametrize("mode, prerendered", [("mono", False), ("stereo", False),
                                               ("stereo", True)])
def test_orbslam3_tracks_the_corridor(corridor_condition, mode, prerendered):
    tmp, dec, sched, gt, vocab = corridor_condition
    out = tmp / f"run_{mode}_{prerendered}"
    extra = []
    if prerendered:     # the pipeline's way: slam-render once, every repeat reads it
        rendered = tmp / f"rendered_{mode}"
        assert main(["slam-render", "--decomposition", str(dec), "--schedule", str(sched),
                     "--out", str(rendered), "--params", json.dumps({"mode": mode})]) == 0
        extra = ["--rendered", str(rendered)]
    assert main(["slam-run", "--decomposition", str(dec), "--schedule", str(sched),
                 "--vocab", str(vocab), "--out", str(out), "--repeat", "1", *extra,
                 "--params", json.dumps({"mode": mode})]) == 0
    status = json.loads((out / "status.json").read_text())
    assert ("rendered" in status) == prerendered
    assert status["ok"], status.get("log_tail")
    assert status["frames_fed"] == 50 and status["frames_ok"] >= 30
    assert status["pace_ms"] == (30.0 if mode == "mono" else 0.0)
    metrics = score_run(out, gt, eval_params({}))
    assert metrics["usable"] and metrics["C"] > 0.6
    if mode == "stereo":       # metric scale: SE(3) alignment, no scale freedom
        assert metrics["ATE"] < 0.1 and metrics["scales"] == [1.0]


@pytest.mark.slow
def test_orbslam3_repeats_in_one_process_track_like_separate_runs(corridor_condition):
    """Two repeats in one engine process, reset between them: both track the corridor."""
    tmp, dec, sched, gt, vocab = corridor_condition
    params = slam_params({"mode": "stereo"})
    outs = [tmp / "one_process" / f"run{r}" for r in range(2)]
    statuses = runner.run_slam_repeats(open_source(decomposition=dec, schedule=sched), outs,
                                       params, [0, 1], vocab=vocab)
    for out, status in zip(outs, statuses, strict=True):
        assert status["ok"], status.get("log_tail")
        assert status["frames_fed"] == 50 and status["frames_ok"] >= 30
        metrics = score_run(out, gt, eval_params({}))
        assert metrics["usable"] and metrics["C"] > 0.6 and metrics["ATE"] < 0.1
    assert statuses[1]["timing"]["position"] == 1 and statuses[1]["timing"]["vocab_load_s"] == 0


@pytest.mark.slow
def test_orbslam3_timeout_is_a_failed_run(corridor_condition):
    tmp, dec, sched, _, vocab = corridor_condition
    out = tmp / "run_timeout"
    assert main(["slam-run", "--decomposition", str(dec), "--schedule", str(sched),
                 "--vocab", str(vocab), "--out", str(out),
                 "--params", json.dumps({"timeout_s": 0.5})]) == 0
    status = json.loads((out / "status.json").read_text())
    assert not status["ok"] and "timed out" in status["reason"]
    assert status["frames_fed"] < 50
    read_tum(out / "trajectory.tum")     # partial, but well formed
