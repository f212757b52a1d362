"""Inputs for the SLAM and scaling benchmarks: simulated sequences ingested into frame tables.

Runs the package CLI exactly as the pipeline's rules do (``simulate-sequence`` →
``ingest-sequence``; ``slam-vocab`` on the frame tables) and keeps what it made, so a second
benchmark run reuses it (delete the folder to start over).

    .venv/bin/python bench/slam_inputs.py --work /tmp/lp-bench --scenarios darklab office_loop
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

CLI = (sys.executable, "-m", "lightning_pipe.cli")
# the default config's camera (config.yaml sim:, recording:) at the pipeline's 320x240
SIM = {"width": 320, "height": 240, "focal_px": 240.0, "baseline_m": 0.12, "noise": True,
       "stereo": False, "topics": {"image": "/cam0/image_raw", "image_right": "/cam1/image_raw",
                                   "camera_info": "/cam0/camera_info",
                                   "camera_info_right": "/cam1/camera_info",
                                   "pose": "/ground_truth/pose", "level": "/light/level"}}
SEEDS = {"darklab": 11, "corridor_window": 12, "metal_door_entry": 13, "office_loop": 14,
         "tunnel_in": 15}


def _run(argv: list[str], log: Path) -> float:
    began = time.perf_counter()
    with open(log, "w") as fh:
        done = subprocess.run([*CLI, *argv], stdout=fh, stderr=subprocess.STDOUT, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv[:1])} failed (exit {done.returncode}); see {log}")
    return time.perf_counter() - began


def sequence(work: Path, scenario: str, frames: int, level: float,
             sim_overrides: dict | None = None, stereo: bool = False) -> dict:
    """Simulate + ingest one sequence (skipped when present); returns paths and timings.

    ``stereo``: record and ingest the right camera too (the table then runs mono or stereo).
    """
    tag = f"{scenario}_f{frames}_l{round(100 * level):03d}" + ("_stereo" if stereo else "")
    bag, table, gt = work / f"{tag}.mcap", work / f"{tag}.parquet", work / f"{tag}.tum"
    out: dict = {"scenario": scenario, "frames": frames, "level": level, "table": str(table),
                 "gt": str(gt), "bag": str(bag)}
    if not bag.exists():
        params = {**SIM, **(sim_overrides or {}), "frames": frames, "stereo": stereo}
        out["simulate_s"] = _run(["simulate-sequence", "--scenario", scenario, "--seed",
                                  str(SEEDS.get(scenario, 0)), "--level", str(level), "--out",
                                  str(bag), "--params", json.dumps(params)],
                                 work / f"{tag}.sim.log")
    if not table.exists():
        ingest = {"topics": SIM["topics"], "stereo": stereo, "association_tolerance_ms": 5.0,
                  "capture_level": level}
        out["ingest_s"] = _run(["ingest-sequence", "--bag", str(bag), "--out", str(table),
                                "--gt-tum", str(gt), "--params", json.dumps(ingest)],
                               work / f"{tag}.ingest.log")
    return out


def vocabulary(work: Path, tables: list[str], depth: int | None = None) -> Path:
    """The vocabulary of these tables that the config schema's defaults train (what this
    tree's pipeline uses), with ``depth`` levels instead of the default's when given."""
    from lightning_pipe.params import defaults

    params = dict(defaults("slam")["vocabulary"])
    if depth is not None:
        params["depth"] = depth
    tag = f"orbvoc_L{params['depth']}"
    vocab = work / f"{tag}.txt"
    if not vocab.exists():
        _run(["slam-vocab", "--frames", *tables, "--out", str(vocab), "--summary",
              str(work / f"{tag}.json"), "--params", json.dumps(params)], work / f"{tag}.log")
    return vocab


def add_input_arguments(ap: argparse.ArgumentParser) -> None:
    """The options that choose the bench's inputs (shared with bench_slam.py)."""
    ap.add_argument("--work", type=Path, default=Path("/tmp/lp-bench"))
    ap.add_argument("--scenarios", nargs="+", default=["darklab", "office_loop",
                                                        "corridor_window"])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--level", type=float, default=0.5)
    ap.add_argument("--stereo", action="store_true",
                    help="stereo recordings (bench_slam.py then also runs the stereo mode)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_input_arguments(ap)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    seqs = [sequence(args.work, s, args.frames, args.level, stereo=args.stereo)
            for s in args.scenarios]
    vocab = vocabulary(args.work, [s["table"] for s in seqs])
    print(json.dumps({"sequences": seqs, "vocab": str(vocab)}, indent=2))


if __name__ == "__main__":
    main()
