# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: a condition's SLAM repeats in one ORB-SLAM3 process against one process each.

Each pipeline run is its own ``slam-run`` (CLI, supervisor, engine child: interpreter
start, imports, vocabulary load, exit), so every repeat pays that overhead again. This asks
what running a condition's repeats one after another in a single engine process would save,
with ``pyorbslam3.Slam.reset()`` between them, and whether the repeats still track like
fresh ones. Per sequence (stereo, the 50 % capture rendered once, as the pipeline renders a
condition once for its repeats) it runs

- ``separate``: ``--repeats`` runs of ``lightning-pipe slam-run --rendered``, one at a time;
- ``one_process``: one child process that builds the system once and tracks the same frames
  ``--repeats`` times, resetting the system between repeats;

and prints seconds per repeat (the subprocess's wall clock, the system build spread over the
repeats), C and ATE (mean ± sd over repeats) and C repeat by repeat (in one process, does a
repeat after a reset track as the first one did?), side by side. Inputs come from
``bench/slam_inputs.py``; run it on otherwise idle cores:

    nice -n 10 .venv/bin/python bench/slam_one_process.py --work /tmp/lp-bench --stereo \\
        --repeats 3
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from slam_inputs import add_input_arguments, sequence, vocabulary  # noqa: E402

from lightning_pipe.evaluation.aggregate import eval_params, score_files  # noqa: E402

PARAMS = {"mode": "stereo"}


def child(job_path: Path) -> None:
    """The one-process setting's engine: build once, track every repeat, reset between."""
    import pyorbslam3 as pos

    from lightning_pipe.slam.worker import _tum_line

    job = json.loads(job_path.read_text())
    left = np.load(job["left"], mmap_mode="r")
    right = np.load(job["right"], mmap_mode="r")
    stamps = np.asarray(job["stamps"], dtype=np.float64)
    slam = pos.Slam(job["vocab"], job["settings"], pos.Sensor.STEREO, use_viewer=False)
    for repeat in range(job["repeats"]):
        if repeat:
            slam.reset()
        with open(Path(job["out"]) / f"rep{repeat}.tum", "w") as trajectory:
            for i, t in enumerate(stamps):
                result = slam.track_stereo(np.ascontiguousarray(left[i]),
                                           np.ascontiguousarray(right[i]), float(t))
                if result.state == pos.TrackingState.OK and result.pose_wc is not None:
                    trajectory.write(_tum_line(float(t), result.pose_wc))
    sys.stdout.flush()
    os._exit(0)  # as the pipeline's worker: ORB-SLAM3's shutdown has hung


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OMP_NUM_THREADS": "1"}


def separate(seq: dict, vocab: Path, rendered: Path, work: Path, repeats: int) -> dict:
    walls, runs = [], []
    for r in range(repeats):
        out = work / "one_process" / "separate" / f"{Path(seq['table']).stem}_r{r}"
        if out.exists():
            shutil.rmtree(out)
        began = time.perf_counter()
        subprocess.run([sys.executable, "-m", "lightning_pipe.cli", "slam-run", "--frames",
                        seq["table"], "--vocab", str(vocab), "--out", str(out), "--repeat",
                        str(r), "--rendered", str(rendered), "--params", json.dumps(PARAMS)],
                       env=_env(), check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        walls.append(time.perf_counter() - began)
        runs.append(out)
    return {"walls": walls, "trajectories": [r / "trajectory.tum" for r in runs],
            "settings": runs[0] / "orbslam3.yaml",
            "stamps": [float(line.split(",")[1]) for line in
                       (runs[0] / "states.csv").read_text().splitlines()[1:]]}


def one_process(seq: dict, vocab: Path, rendered: Path, work: Path, repeats: int,
                settings: Path, stamps: list[float]) -> dict:
    out = work / "one_process" / "single" / Path(seq["table"]).stem
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    job = {"left": str(rendered / "left.npy"), "right": str(rendered / "right.npy"),
           "stamps": stamps, "vocab": str(vocab), "settings": str(settings), "out": str(out),
           "repeats": repeats}
    (out / "job.json").write_text(json.dumps(job))
    began = time.perf_counter()
    subprocess.run([sys.executable, __file__, "--child", str(out / "job.json")], env=_env(),
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - began
    return {"walls": [wall / repeats] * repeats,
            "trajectories": [out / f"rep{r}.tum" for r in range(repeats)]}


def _ms(values: list[float]) -> str:
    arr = np.asarray(values, dtype=float)
    return f"{arr.mean():.3f}±{arr.std(ddof=1) if len(arr) > 1 else 0.0:.3f}"


def main() -> None:
    if sys.argv[1:2] == ["--child"]:
        child(Path(sys.argv[2]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_input_arguments(ap)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if not args.stereo:
        raise SystemExit("--stereo: the setting it measures is the default stereo SLAM")
    args.work.mkdir(parents=True, exist_ok=True)
    seqs = [sequence(args.work, s, args.frames, args.level, stereo=True) for s in args.scenarios]
    vocab = vocabulary(args.work, [s["table"] for s in seqs])
    params = eval_params({})
    print(f"{args.frames} frames, {args.repeats} repeats per sequence, one at a time; "
          "s/repeat = subprocess wall (one_process: its build spread over the repeats)")
    totals: dict[str, list[float]] = {"separate": [], "one_process": []}
    for seq in seqs:
        rendered = args.work / "rendered" / Path(seq["table"]).stem
        if not rendered.is_dir():
            subprocess.run([sys.executable, "-m", "lightning_pipe.cli", "slam-render",
                            "--frames", seq["table"], "--out", str(rendered), "--params",
                            json.dumps(PARAMS)], env=_env(), check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        sep = separate(seq, vocab, rendered, args.work, args.repeats)
        one = one_process(seq, vocab, rendered, args.work, args.repeats, sep["settings"],
                          sep["stamps"])
        for name, res in (("separate", sep), ("one_process", one)):
            scores = [score_files(seq["gt"], t, "stereo", None, params)
                      for t in res["trajectories"]]
            totals[name] += res["walls"]
            by_repeat = " ".join(f"{m['C']:.3f}" for m in scores)
            print(f"  {seq['scenario']:16s} {name:11s} s/repeat {np.mean(res['walls']):5.2f}  "
                  f"C {_ms([m['C'] for m in scores])}  ATE {_ms([m['ATE'] for m in scores])} m"
                  f"  (C by repeat: {by_repeat})",
                  flush=True)
    sep_s, one_s = np.mean(totals["separate"]), np.mean(totals["one_process"])
    print(f"all sequences: separate {sep_s:.2f} s/repeat, one_process {one_s:.2f} "
          f"({one_s / sep_s:.2f}x)")


if __name__ == "__main__":
    main()
