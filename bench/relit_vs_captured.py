"""Benchmark: SLAM on relit frames against SLAM on real captures of the same path, level by level.

Table II judges schedules on CLID's relit frames. This asks how faithful those frames are
away from the capture level, by the only measure that matters here, SLAM itself: for each
sequence and level k, the virtual robot re-records the path at constant k
(``simulate-sequence --schedule``; the 50 % capture and the 100 % reference recording are
reused), stereo ORB-SLAM3 runs ``--repeats`` times on those real captures and on the relit
frames at k, and the table prints median WRMSE (min–max) and the tracked fraction side by
side. Run it in a finished main job's directory, on training sequences only, with nothing
else running:

    nice -n 10 flock /tmp/heavy.lock .venv/bin/python bench/relit_vs_captured.py \\
        --sequences corridor_window darklab metal_door_entry --levels 0.2 0.5 0.8 1.0 \\
        --work /tmp/lp-relit-vs-captured --out /tmp/lp-relit-vs-captured/result.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from lightning_pipe.slam.settings import WORKFLOW_KEYS

ROOT = Path(__file__).resolve().parents[1]
LP = [sys.executable, "-m", "lightning_pipe.cli"]


def run(argv: list[str], log: Path) -> None:
    with log.open("w") as fh:
        subprocess.run(argv, check=True, stdout=fh, stderr=subprocess.STDOUT)


def level_tag(level: float) -> str:
    return f"{round(level * 100):03d}"


def captured_table(seq: str, level: float, settings: dict, config: dict, work: Path) -> Path:
    """The frame table of a real capture of ``seq``'s path at constant ``level``."""
    tag = level_tag(level)
    if tag == level_tag(settings["capture_level"]):
        return Path(f"results/frames/{seq}/capture.parquet")
    if level in settings["references"]:
        return Path(f"results/frames/{seq}/ref{tag}.parquet")
    out = work / "frames" / seq / f"c{tag}.parquet"
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    bag = out.with_suffix(".mcap")
    sim = {**config["sim"], "frames": settings["frames"], "stereo": settings["stereo"],
           "topics": settings["topics"]}
    run([*LP, "simulate-sequence", "--scenario", settings["scenario"], "--seed",
         str(settings["seed"]), "--schedule", f"results/schedules/{seq}/const{tag}.parquet",
         "--out", str(bag), "--params", json.dumps(sim)], out.with_suffix(".sim.log"))
    ingest = {"association_tolerance_ms": settings["association_tolerance_ms"],
              "stereo": settings["stereo"], "topics": settings["topics"]}
    run([*LP, "ingest-sequence", "--bag", str(bag), "--out", str(out), "--gt-tum",
         str(out.with_suffix(".tum")), "--params", json.dumps(ingest)],
        out.with_suffix(".ingest.log"))
    bag.unlink()
    return out


def slam_condition(seq: str, kind: str, level: float, table: Path | None, slam: dict,
                   power: dict, config_evaluation: dict, repeats: int, work: Path,
                   decompositions: Path = Path("results/relit")) -> dict:
    tag = level_tag(level)
    cond = work / "runs" / seq / f"{kind}{tag}"
    cond.mkdir(parents=True, exist_ok=True)
    schedule = f"results/schedules/{seq}/const{tag}.parquet"
    source = (["--frames", str(table)] if kind == "captured" else
              ["--decomposition", str(decompositions / f"{seq}.parquet"), "--schedule", schedule])
    runs = []
    for r in range(repeats):
        out = cond / f"run{r}"
        run([*LP, "slam-run", *source, "--vocab", "results/slam/vocabulary/orbvoc.txt",
             "--out", str(out), "--repeat", str(r), "--params", json.dumps(slam)],
            cond / f"run{r}.log")
        runs.append(str(out))
    result = cond / "condition.json"
    evaluation = {**config_evaluation, "power": power}
    run([*LP, "evaluate-condition", "--gt", f"results/frames/{seq}/capture.tum", "--runs", *runs,
         "--schedule", schedule, "--out", str(result), "--params", json.dumps(evaluation)],
        cond / "evaluate.log")
    data = json.loads(result.read_text())
    wrmse = [np.inf if r["WRMSE"] is None else r["WRMSE"] for r in data["runs"]]
    return {"sequence": seq, "frames": kind, "level": level, "WRMSE": wrmse,
            "tracked": [r["tracked_fraction"] for r in data["runs"]]}


def cell(result: dict) -> str:
    w = result["WRMSE"]
    return (f"{np.median(w):.2f} ({min(w):.2f}–{max(w):.2f}), "
            f"tracked {np.median(result['tracked']):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=ROOT / "config.yaml")
    ap.add_argument("--sequences", nargs="+", required=True)
    ap.add_argument("--levels", type=float, nargs="+", default=[0.2, 0.5, 0.8, 1.0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--work", type=Path, default=Path("/tmp/lp-relit-vs-captured"))
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=DIR",
                    help="also run relit frames of the decompositions DIR/{seq}.parquet "
                         "(e.g. another relighting setting), labelled NAME")
    ap.add_argument("--out", type=Path, help="also write the runs as JSON here")
    args = ap.parse_args()
    kinds = {"captured": Path(), "relit": Path("results/relit")}
    for spec in args.variant:
        name, _, directory = spec.partition("=")
        if not name or not directory or name in kinds:
            sys.exit(f"--variant {spec!r}: expected a new NAME=DIR")
        kinds[name] = Path(directory)
    config = yaml.safe_load(args.config.read_text())
    slam = {k: v for k, v in config["slam"].items()
            if k not in (*WORKFLOW_KEYS, "repeats")}
    results = []
    for seq in args.sequences:
        entry = config["sequences"][seq]
        if entry.get("role") != "train":
            sys.exit(f"{seq}: not a training sequence (tune and diagnose on training data only)")
        settings = {**config["recording"], **entry}
        for level in args.levels:
            table = captured_table(seq, level, settings, config, args.work)
            for kind, directory in kinds.items():
                results.append(slam_condition(seq, kind, level, table, slam, config["power"],
                                              config["evaluation"], args.repeats, args.work,
                                              directory))
    levels = [f"{round(k * 100)} %" for k in args.levels]
    print("| sequence | frames | " + " | ".join(levels) + " |")
    print("|---|---|" + "---|" * len(levels))
    for seq in args.sequences:
        for kind in kinds:
            row = [cell(r) for r in results if r["sequence"] == seq and r["frames"] == kind]
            print(f"| {seq} | {kind} | " + " | ".join(row) + " |")
    if args.out:
        args.out.write_text(json.dumps(results, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
