"""Benchmark the SLAM stage on the synthetic corridor: vocabulary training, seconds per run
(monocular paced, stereo), and how many runs fit on this machine at once before the tracker
falls behind its pace.

    .venv/bin/python bench/bench_slam.py --frames 200 --parallel 1 2 3 --out benchmarks/slam

Writes ``<out>/bench_slam.json`` and prints one line per measurement. Uses the CLI
(``lightning-pipe slam-run``) in concurrent subprocesses, exactly as the pipeline would.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# The synthetic corridor is a test fixture (tests/fixtures/), not part of the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from fixtures.slam import Corridor, pose_to_tum  # noqa: E402

from lightning_pipe.evaluation.aggregate import eval_params, score_run  # noqa: E402
from lightning_pipe.imaging import linear_to_gray8  # noqa: E402
from lightning_pipe.oracle.baselines import constant_schedule  # noqa: E402
from lightning_pipe.relight import decomposition_writer  # noqa: E402
from lightning_pipe.schedules import write_schedule  # noqa: E402
from lightning_pipe.slam.settings import DEFAULTS  # noqa: E402
from lightning_pipe.slam.vocabulary import descriptors_of_frames, train_vocabulary  # noqa: E402


def make_inputs(out: Path, n: int) -> tuple[Path, Path, Path, list[np.ndarray]]:
    corridor = Corridor()
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 100_000_000
    meta = {"intrinsics": corridor.intrinsics, "baseline_m": corridor.baseline_m,
            "light_colour": [1.0, 1.0, 1.0]}
    dec = out / "corridor.parquet"
    gray = []
    rights = corridor.frames(n, right=True)
    with decomposition_writer(dec, corridor.height, corridor.width, meta, stereo=True) as w:
        for i, (_, ambient, light) in enumerate(corridor.frames(n)):
            _, ar, lr = next(rights)
            w.append(frame_index=i, timestamp_ns=stamps[i], ambient=ambient, light=light,
                     ambient_right=ar, light_right=lr)
            gray.append(linear_to_gray8(np.clip(ambient + 0.5 * light, 0, 1)))
    sched = write_schedule(out / "const050.parquet", constant_schedule(
        0.5, np.round(np.arange(11) * 0.1, 1), np.arange(n), stamps))
    gt = out / "gt.tum"
    gt.write_text("".join(f"{t * 1e-9:.9f} " + " ".join(f"{v:.9f}" for v in pose_to_tum(p))
                          + "\n" for t, p in zip(stamps, corridor.poses(n), strict=True)))
    return dec, sched, gt, gray


def run_batch(out: Path, tag: str, count: int, mode: str, dec: Path, sched: Path,
              vocab: Path, gt: Path) -> list[dict]:
    """``count`` runs started together; returns their status + metrics."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    procs, dirs = [], []
    for r in range(count):
        d = out / "runs" / f"{tag}_{mode}_p{count}_r{r}"
        if d.exists():
            import shutil

            shutil.rmtree(d)
        dirs.append(d)
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "lightning_pipe.cli", "slam-run", "--decomposition",
             str(dec), "--schedule", str(sched), "--vocab", str(vocab), "--out", str(d),
             "--repeat", str(r), "--params", json.dumps({"mode": mode})],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    for p in procs:
        p.wait()
    results = []
    for d in dirs:
        status = json.loads((d / "status.json").read_text())
        metrics = score_run(d, gt, eval_params({}))
        results.append({"ok": status["ok"], "total_s": status["total_s"],
                        "wall_s": status["wall_s"], "render_s": status["render_s"],
                        "frames_ok": status["frames_ok"], **status.get("timing", {}),
                        "C": metrics["C"], "ATE": metrics["ATE"], "WRMSE": metrics["WRMSE"]})
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--parallel", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--modes", nargs="+", default=["mono", "stereo"])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/slam"))
    parser.add_argument("--vocab", type=Path, help="reuse a vocabulary instead of training")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    report: dict = {"frames": args.frames, "cpus": os.cpu_count()}
    began = time.perf_counter()
    dec, sched, gt, gray = make_inputs(args.out, args.frames)
    report["make_inputs_s"] = round(time.perf_counter() - began, 2)
    vocab = args.vocab
    if vocab is None:
        began = time.perf_counter()
        docs = descriptors_of_frames(gray, fast_threshold=DEFAULTS["orb"]["ini_th_fast"])
        extract_s = time.perf_counter() - began
        began = time.perf_counter()
        v = train_vocabulary(docs, 10, 5, seed=0)
        report["vocab"] = {"k": 10, "L": 5, "frames": len(gray),
                           "descriptors": int(sum(len(d) for d in docs)), "words": v.num_words,
                           "extract_s": round(extract_s, 2),
                           "train_s": round(time.perf_counter() - began, 2)}
        vocab = args.out / "vocab.txt"
        v.write(vocab)
        report["vocab"]["bytes"] = vocab.stat().st_size
        print("vocabulary:", report["vocab"], flush=True)
    report["batches"] = []
    for mode in args.modes:
        for count in args.parallel:
            began = time.perf_counter()
            results = run_batch(args.out, "b", count, mode, dec, sched, vocab, gt)
            batch = {"mode": mode, "parallel": count,
                     "batch_wall_s": round(time.perf_counter() - began, 2), "runs": results}
            report["batches"].append(batch)
            cs = [r["C"] for r in results]
            print(f"{mode:6s} x{count}: batch {batch['batch_wall_s']:6.1f} s | per run "
                  f"{np.mean([r['total_s'] for r in results]):5.1f} s | track ms mean "
                  f"{np.mean([r.get('track_ms_mean', np.nan) for r in results]):5.1f} p95 "
                  f"{np.mean([r.get('track_ms_p95', np.nan) for r in results]):5.1f} | "
                  f"slower-than-pace frames {[r.get('frames_slower_than_pace') for r in results]}"
                  f" | C {[round(c, 3) for c in cs]}", flush=True)
    (args.out / "bench_slam.json").write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
