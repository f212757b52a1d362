"""Benchmark: seconds per ORB-SLAM3 run and its trajectory ratio C, before and after, side by side.

Every run is ``lightning-pipe slam-run --frames TABLE ...`` in a subprocess, exactly as the
pipeline's ``slam_real`` rule runs it, on simulated sequences ingested into frame tables
(``bench/slam_inputs.py`` makes them, once). Settings:

- ``before``: the code of ``--before-rev`` (default: the commit this work started from,
  extracted with ``git archive``) at today's pacing (30 ms per frame, mono);
- ``pace<N>``: this tree's code at N ms per frame (``slam.pace_ms``);
- ``parallel<P>``: the ``--after`` pacing with P runs started together (seconds per run =
  batch wall / P: what the pipeline gains by giving SLAM more slots on 2 cores).
- ``stereo`` (with ``--stereo``: the recordings then carry the right camera, and every other
  setting runs them monocular as before): this tree's code in ``slam.mode: stereo``, unpaced;
- ``stereo_rendered_once`` (with ``--stereo``): the same, with each sequence's frames rendered
  once by ``slam-render`` and read by every repeat (``slam-run --rendered``), as the pipeline
  runs a condition's repeats; the render's wall is spread over the repeats.
- ``stereo_once_vocab_L5`` (with ``--stereo``): the same with the 'before' config's deeper
  vocabulary (L = 5), so the vocabulary's share of the cut shows on its own. 'before' always
  reads the L = 5 vocabulary it was configured with; this tree's settings the schema default.
- ``stereo_once_nf<N>`` (with ``--stereo --features N ...``): rendered once, with ORB-SLAM3
  extracting N features per image (``slam.orb.n_features``; the default is 1000) — the cost
  of a stereo run is its tracking loop's CPU (extraction, matching, local BA all grow with
  the features), so this asks what fewer features cost in tracking.

Each setting runs every sequence ``--repeats`` times; it prints seconds per run (the
subprocess's wall clock: what a Snakemake job costs), where the child's time went (interpreter
start, imports, vocabulary load, tracking loop, exit; this tree's code only) and C per
sequence (mean ± sd over repeats), then one line per setting with C's change from
``before`` in units of before's repeat spread. Run it under the heavy lock:

    nice -n 10 flock /tmp/heavy.lock .venv/bin/python bench/bench_slam.py --work /tmp/lp-bench \\
        --paces 30 12 --after 30 --parallel 2 4 --repeats 3 --out /tmp/lp-bench/slam.json
    nice -n 10 flock /tmp/heavy.lock .venv/bin/python bench/bench_slam.py --work /tmp/lp-bench \
        --stereo --paces 30 --parallel --repeats 3 --out /tmp/lp-bench/slam_stereo.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from slam_inputs import add_input_arguments, sequence, vocabulary  # noqa: E402

from lightning_pipe.evaluation.aggregate import eval_params, score_run  # noqa: E402

# The vocabulary depth of the 'before' code's default config (f26bbed: k = 10, L = 5); this
# tree's settings use the config schema's default (L = 4 since the vocabulary cut).
BEFORE_VOCAB_DEPTH = 5


def before_tree(rev: str, work: Path) -> Path:
    """``src/`` of an older commit, extracted once (its code is what 'before' runs)."""
    dest = work / f"src_{rev}"
    if not (dest / "src").is_dir():
        dest.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"],
                                 capture_output=True, check=True).stdout
        tar_path = dest / "src.tar"
        tar_path.write_bytes(archive)
        with tarfile.open(tar_path) as tar:
            tar.extractall(dest, filter="data")
        tar_path.unlink()
    return dest / "src"


def start_run(src: Path, table: str, vocab: Path, out: Path, repeat: int,
              params: dict, rendered: Path | None = None) -> tuple[subprocess.Popen, float]:
    if out.exists():
        shutil.rmtree(out)
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1"}
    extra = [] if rendered is None else ["--rendered", str(rendered)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "lightning_pipe.cli", "slam-run", "--frames", table,
         "--vocab", str(vocab), "--out", str(out), "--repeat", str(repeat), *extra,
         "--params", json.dumps(params)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return proc, time.perf_counter()


def render_once(src: Path, seqs: list[dict], work: Path, params: dict) -> tuple[dict, float]:
    """``slam-render`` each sequence once (as the pipeline does per condition); total wall."""
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1"}
    dirs, began = {}, time.perf_counter()
    for s in seqs:
        out = work / "rendered" / Path(s["table"]).stem
        if out.exists():
            shutil.rmtree(out)
        subprocess.run([sys.executable, "-m", "lightning_pipe.cli", "slam-render", "--frames",
                        s["table"], "--out", str(out), "--params", json.dumps(params)],
                       env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        dirs[s["table"]] = out
    return dirs, time.perf_counter() - began


def finish_run(proc: subprocess.Popen, began: float, out: Path, gt: str) -> dict:
    # wait4: the CLI's CPU time including the SLAM child it waited for
    _, _, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - began
    cpu = usage.ru_utime + usage.ru_stime
    status = json.loads((out / "status.json").read_text())
    metrics = score_run(out, gt, eval_params({}))
    return {"run_s": round(wall, 3), "cpu_s": round(cpu, 3), "ok": status["ok"], "slam_wall_s": status.get("wall_s"),
            "render_s": status.get("render_s"), "frames_ok": status.get("frames_ok"),
            "phases_s": status.get("phases_s", {}),
            "vocab_load_s": (status.get("timing") or {}).get("vocab_load_s"),
            "loop_s": (status.get("timing") or {}).get("loop_s"),
            "track_ms_mean": (status.get("timing") or {}).get("track_ms_mean"),
            "C": metrics["C"], "ATE": metrics["ATE"]}


def run_setting(name: str, src: Path, seqs: list[dict], vocab: Path, work: Path,
                repeats: int, params: dict, parallel: int = 1,
                prerender: bool = False) -> dict:
    """Every sequence × repeat, ``parallel`` at a time; returns runs and the batch walls.

    ``prerender``: render each sequence once first and let its repeats read it; that
    render's wall counts into seconds per run (spread over the repeats).
    """
    jobs = [(s, r) for r in range(repeats) for s in seqs]
    runs: list[dict] = []
    walls = []
    rendered: dict = {}
    if prerender:
        rendered, render_wall = render_once(src, seqs, work, params)
        walls.append(render_wall)
    for lo in range(0, len(jobs), parallel):
        batch = jobs[lo:lo + parallel]
        began = time.perf_counter()
        started = []
        for s, r in batch:
            out = work / "runs" / name / f"{Path(s['table']).stem}_r{r}"
            started.append((s, r, out, *start_run(src, s["table"], vocab, out, r, params,
                                                  rendered.get(s["table"]))))
        for s, r, out, proc, t0 in started:
            res = finish_run(proc, t0, out, s["gt"])
            runs.append({"sequence": s["scenario"], "repeat": r, **res})
        walls.append(time.perf_counter() - began)
    return {"setting": name, "params": params, "parallel": parallel, "runs": runs,
            "seconds_per_run": round(float(sum(walls)) / len(jobs), 3),
            "batch_walls_s": [round(w, 2) for w in walls]}


def _ms(values: list[float]) -> str:
    arr = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if not len(arr):
        return "   n/a     "
    return f"{arr.mean():.3f}±{arr.std(ddof=1) if len(arr) > 1 else 0.0:.3f}"


def summarise(result: dict, seq_names: list[str], before: dict | None) -> dict:
    runs = result["runs"]
    per_seq = {s: [r["C"] for r in runs if r["sequence"] == s] for s in seq_names}
    phases = {}
    for key in ("start", "imports", "vocab_load", "setup_other", "loop", "exit"):
        vals = [r["phases_s"].get(key) for r in runs if r["phases_s"]]
        if vals:
            phases[key] = round(float(np.mean(vals)), 3)
    wrapper = [r["run_s"] - (r["slam_wall_s"] or 0) for r in runs]
    out = {"setting": result["setting"], "seconds_per_run": result["seconds_per_run"],
           "run_s": _ms([r["run_s"] for r in runs]),
           "cpu_s_per_run": round(float(np.mean([r["cpu_s"] for r in runs])), 2),
           "frames_ok_mean": round(float(np.mean([r["frames_ok"] or 0 for r in runs])), 1),
           "cli_outside_child_s": round(float(np.mean(wrapper)), 3), "child_phases_s": phases,
           "C_by_sequence": {s: _ms(v) for s, v in per_seq.items()},
           "C_mean": round(float(np.mean([r["C"] for r in runs])), 4),
           "ATE_by_sequence": {s: _ms([r["ATE"] for r in runs if r["sequence"] == s])
                               for s in seq_names},
           "runs_ok": sum(r["ok"] for r in runs), "runs": len(runs)}
    if before is not None:
        # change of each sequence's mean C, in units of before's repeat sd of that sequence
        deltas = {}
        for s in seq_names:
            b = np.asarray([r["C"] for r in before["runs"] if r["sequence"] == s])
            a = np.asarray(per_seq[s])
            sd = float(b.std(ddof=1)) if len(b) > 1 else float("nan")
            deltas[s] = round(float((a.mean() - b.mean()) / sd), 2) if sd > 0 else None
        out["dC_in_before_sd"] = deltas
        out["speedup_vs_before"] = round(before["seconds_per_run"] / result["seconds_per_run"], 2)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_input_arguments(ap)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--before-rev", default="f26bbed", help="commit whose code 'before' runs")
    ap.add_argument("--paces", type=float, nargs="*", default=[30.0, 12.0],
                    help="ms per frame, this tree's code")
    ap.add_argument("--after", type=float, default=30.0, help="the pace of the parallel runs")
    ap.add_argument("--parallel", type=int, nargs="*", default=[2])
    ap.add_argument("--features", type=int, nargs="*", default=[],
                    help="with --stereo: also run rendered once at these slam.orb.n_features")
    ap.add_argument("--out", type=Path, help="also write everything as JSON here")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    seqs = [sequence(args.work, s, args.frames, args.level, stereo=args.stereo)
            for s in args.scenarios]
    tables = [s["table"] for s in seqs]
    vocab = vocabulary(args.work, tables)
    vocab_before = vocabulary(args.work, tables, BEFORE_VOCAB_DEPTH)
    names = [s["scenario"] for s in seqs]
    results = [run_setting("before", before_tree(args.before_rev, args.work), seqs,
                           vocab_before, args.work, args.repeats, {})]
    here = ROOT / "src"
    for pace in args.paces:
        results.append(run_setting(f"pace{pace:g}", here, seqs, vocab, args.work, args.repeats,
                                   {"pace_ms": pace}))
    for p in args.parallel:
        results.append(run_setting(f"pace{args.after:g}_parallel{p}", here, seqs, vocab,
                                   args.work, args.repeats, {"pace_ms": args.after}, parallel=p))
    if args.stereo:
        results.append(run_setting("stereo", here, seqs, vocab, args.work, args.repeats,
                                   {"mode": "stereo"}))
        results.append(run_setting("stereo_rendered_once", here, seqs, vocab, args.work,
                                   args.repeats, {"mode": "stereo"}, prerender=True))
        results.append(run_setting(f"stereo_once_vocab_L{BEFORE_VOCAB_DEPTH}", here, seqs,
                                   vocab_before, args.work, args.repeats, {"mode": "stereo"},
                                   prerender=True))
        for n in args.features:
            results.append(run_setting(f"stereo_once_nf{n}", here, seqs, vocab, args.work,
                                       args.repeats,
                                       {"mode": "stereo", "orb": {"n_features": n}},
                                       prerender=True))
    summaries = [summarise(r, names, results[0] if i else None) for i, r in enumerate(results)]
    print(f"{args.frames} frames/run, {len(names)} sequences x {args.repeats} repeats, "
          f"{os.cpu_count()} CPUs; C as mean±sd over repeats")
    print(f"{'setting':22s} {'s/run':>6s} {'speedup':>7s} {'CPU s':>6s} {'OK fr':>6s} "
          f"{'C mean':>7s}  "
          + "  ".join(f"{n:>16s}" for n in names) + "  dC/sd(before)")
    for s in summaries:
        print(f"{s['setting']:22s} {s['seconds_per_run']:6.2f} "
              f"{s.get('speedup_vs_before', 1.0):7.2f} {s['cpu_s_per_run']:6.2f} "
              f"{s['frames_ok_mean']:6.1f} {s['C_mean']:7.3f}  "
              + "  ".join(f"{s['C_by_sequence'][n]:>16s}" for n in names)
              + f"  {s.get('dC_in_before_sd', '')}")
    print("ATE (m) as mean±sd over repeats:")
    for s in summaries:
        print(f"  {s['setting']:22s} " + "  ".join(f"{n} {s['ATE_by_sequence'][n]}" for n in names))
    print("where the time goes (mean s per run; 'outside' = CLI process around the child):")
    for s in summaries:
        print(f"  {s['setting']:22s} outside {s['cli_outside_child_s']:.2f}  "
              + "  ".join(f"{k} {v:.2f}" for k, v in s["child_phases_s"].items()))
    if args.out:
        args.out.write_text(json.dumps({"summaries": summaries, "results": results}, indent=2))


if __name__ == "__main__":
    main()
