"""Benchmark: how the cheap-to-scale stages' cost grows with frames per sequence.

For each length (default 100 / 200 / 400 frames of one scenario at 320×240) it runs the
stages the way the pipeline's rules do, one CLI subprocess each: ``simulate-sequence``,
``ingest-sequence``, ``relight`` (a CLID checkpoint of the default architecture, random
weights: the cost does not depend on the weights), ``scores`` (the whole sequence as one
chunk, the default scorer and matcher) and ``oracle`` (fixed weights). It prints seconds
per frame by stage and each job's peak RSS (from ``wait4``: the child's own maximum resident
set). Per-frame seconds should be flat in the length; so should peak memory, since every
stage streams its frames — a peak that grows with the length is reported as such.

    nice -n 10 flock /tmp/heavy.lock .venv/bin/python bench/bench_scaling.py \\
        --work /tmp/lp-scaling --frames 100 200 400 [--size 160 120] --out /tmp/lp-scaling/s.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from slam_inputs import CLI, SEEDS, SIM  # noqa: E402

LEVELS = [round(0.1 * i, 1) for i in range(11)]
STAGES = ("simulate", "ingest", "relight", "scores", "oracle")


def run_cli(argv: list[str], log: Path) -> tuple[float, float]:
    """(wall s, peak RSS MB) of one CLI subprocess; exits on failure, naming the log."""
    began = time.perf_counter()
    with open(log, "w") as fh:
        proc = subprocess.Popen([*CLI, *argv], stdout=fh, stderr=subprocess.STDOUT,
                                env={**os.environ, "OMP_NUM_THREADS": "1"})
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - began
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{argv[0]} failed (exit {proc.returncode}); see {log}")
    return wall, usage.ru_maxrss / 1024.0  # Linux: KiB


MAKE_MODEL = """
import sys, torch
from lightning_pipe.clid.checkpoint import save_checkpoint
from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.clid.model import CLIDNet
torch.manual_seed(0)
model = CLIDNet(ModelConfig(depth=3, base_channels=16, head="ambient_ratio", norm="batch"))
save_checkpoint(sys.argv[1], model.eval(), {"image_size": [240, 320]})
"""


def make_model(path: Path) -> None:
    """A CLID checkpoint of the default config's architecture (random weights).

    Made in a child: this process must stay small, because a child's peak RSS as ``wait4``
    reports it starts from the parent's size at fork.
    """
    subprocess.run([sys.executable, "-c", MAKE_MODEL, str(path)], check=True)


def one_length(work: Path, scenario: str, frames: int, model: Path, size: tuple[int, int]
               ) -> dict:
    width, height = size
    camera = {**SIM, "frames": frames, "width": width, "height": height,
              "focal_px": SIM["focal_px"] * width / SIM["width"]}
    tag = f"{scenario}_f{frames}_{width}x{height}"
    d = work / tag
    d.mkdir(parents=True, exist_ok=True)
    bag, table, gt = d / "capture.mcap", d / "capture.parquet", d / "gt.tum"
    relit, scores, sched = d / "relit.parquet", d / "scores.npz", d / "oracle.parquet"
    for stale in (bag, table, gt, relit, scores, sched):
        if stale.exists():
            stale.unlink()
    weights = d / "weights.json"
    weights.write_text(json.dumps({"lambda_D": 1.0, "lambda_P": 0.3, "lambda_M": 1.0,
                                   "lambda_S": 0.2}))
    steps = {
        "simulate": ["simulate-sequence", "--scenario", scenario, "--seed",
                     str(SEEDS.get(scenario, 0)), "--level", "0.5", "--out", str(bag),
                     "--params", json.dumps(camera)],
        "ingest": ["ingest-sequence", "--bag", str(bag), "--out", str(table), "--gt-tum", str(gt),
                   "--params", json.dumps({"topics": SIM["topics"], "stereo": False,
                                           "association_tolerance_ms": 5.0,
                                           "capture_level": 0.5})],
        "relight": ["relight", "--model", str(model), "--frames", str(table), "--out", str(relit),
                    "--params", json.dumps({"device": "cpu", "seed": 0,
                                            "model": {"depth": 3, "base_channels": 16,
                                                      "head": "ambient_ratio", "norm": "batch"}}),
                    "--threads", "1"],
        "scores": ["scores", "--decomposition", str(relit), "--out", str(scores), "--no-progress",
                   "--params", json.dumps({"levels": LEVELS, "seed": 0, "batch_frames": 4,
                                           "scorer": {"name": "stability"},
                                           "matcher": {"name": "orb", "nfeatures": 500,
                                                       "geometry": "fundamental"}})],
        "oracle": ["oracle", "--scores", str(scores), "--decomposition", str(relit),
                   "--weights", str(weights), "--out", str(sched),
                   "--params", json.dumps({"levels": LEVELS, "seed": 0,
                                           "power": {"slope": 21.3636, "intercept": 9.5455}})],
    }
    out: dict = {"frames": frames}
    for stage in STAGES:
        wall, rss = run_cli(steps[stage], d / f"{stage}.log")
        out[stage] = {"wall_s": round(wall, 3), "s_per_frame": round(wall / frames, 5),
                      "peak_rss_MB": round(rss, 1)}
        print(f"  {frames:4d} frames {stage:9s} {wall:7.2f} s  {1000 * wall / frames:7.2f} ms/frame"
              f"  peak RSS {rss:7.1f} MB", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/lp-scaling"))
    ap.add_argument("--scenario", default="office_loop")
    ap.add_argument("--frames", type=int, nargs="+", default=[100, 200, 400])
    ap.add_argument("--size", type=int, nargs=2, default=[320, 240], metavar=("W", "H"),
                    help="camera size (the pipeline's is 320 240)")
    ap.add_argument("--out", type=Path, help="also write the results as JSON here")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    model = args.work / "clid_default_random.pt"
    if not model.exists():
        make_model(model)
    rows = [one_length(args.work, args.scenario, n, model, tuple(args.size)) for n in args.frames]
    print(f"\nseconds per frame by stage ({args.scenario}, {args.size[0]}x{args.size[1]}, 1 thread; "
          "includes each CLI's start-up, which a longer sequence amortises):")
    print(f"{'stage':9s} " + " ".join(f"{r['frames']:>10d}" for r in rows)
          + "   peak RSS MB " + " ".join(f"{r['frames']:>7d}" for r in rows))
    growth = {}
    for stage in STAGES:
        print(f"{stage:9s} " + " ".join(f"{r[stage]['s_per_frame']:10.4f}" for r in rows)
              + "               " + " ".join(f"{r[stage]['peak_rss_MB']:7.0f}" for r in rows))
        first, last = rows[0][stage]["peak_rss_MB"], rows[-1][stage]["peak_rss_MB"]
        growth[stage] = round(last / first, 2)
    ratio = rows[-1]["frames"] / rows[0]["frames"]
    print(f"peak RSS at {rows[-1]['frames']} / at {rows[0]['frames']} frames (x{ratio:g} frames): "
          + ", ".join(f"{k} x{v}" for k, v in growth.items()))
    if args.out:
        args.out.write_text(json.dumps({"scenario": args.scenario, "rows": rows,
                                        "peak_rss_growth": growth}, indent=2))


if __name__ == "__main__":
    main()
