"""Benchmark: the score cache on a 320x240 synthetic sequence (K = 11), one core.

Reports pairs per second of the matcher, encodings performed against the naive count
(two per pair), and where the time goes (sensor recordings, utility scorer, ORB encoding,
pair scoring), extrapolated to a 200-frame sequence.

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_matching.py [--frames 20] [--out FILE]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402

# The synthetic wall is a test fixture (tests/fixtures/), not part of the package.
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from fixtures.scores import write_synthetic_decomposition  # noqa: E402

from lightning_pipe.capture import sensor_from_metadata  # noqa: E402
from lightning_pipe.relight import DecompositionTable  # noqa: E402
from lightning_pipe.scores import cache as cache_module  # noqa: E402
from lightning_pipe.scores.cache import compute_chunk  # noqa: E402
from lightning_pipe.scores.matching import build_matcher  # noqa: E402
from lightning_pipe.scores.utility import build_scorer  # noqa: E402


class Timed:
    """Wrap an object's methods to accumulate CPU time per method name."""

    def __init__(self, inner, methods, clock):
        self._inner, self._clock = inner, clock
        for name in methods:
            setattr(self, name, self._wrap(getattr(inner, name), name))

    def _wrap(self, fn, name):
        def timed(*a, **kw):
            t = time.process_time()
            try:
                return fn(*a, **kw)
            finally:
                self._clock[name] = self._clock.get(name, 0.0) + time.process_time() - t
        return timed

    def __getattr__(self, name):
        return getattr(self._inner, name)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--params", default="{}", help='{"scorer": {...}, "matcher": {...}}')
    ap.add_argument("--out", help="also write the results as JSON here")
    args = ap.parse_args()
    params = json.loads(args.params)
    levels = np.round(np.linspace(0, 1, 11), 1).astype(np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_synthetic_decomposition(Path(tmp) / "bench.parquet", frames=args.frames,
                                             height=args.height, width=args.width,
                                             ambient=0.02, light_gain=1.5,
                                             specular=(args.width * 2 // 3, 0, args.width,
                                                       args.height // 2), specular_gain=6.0)
        table = DecompositionTable(path)
        clock: dict[str, float] = {}
        record = cache_module.frame_captures

        def timed_record(*a, **kw):
            t = time.process_time()
            try:
                return record(*a, **kw)
            finally:
                clock["record"] = clock.get("record", 0.0) + time.process_time() - t

        cache_module.frame_captures = timed_record
        scorer = Timed(build_scorer(params.get("scorer")), ["utility"], clock)
        matcher = Timed(build_matcher(params.get("matcher")), ["encode", "score"], clock)
        wall, cpu = time.perf_counter(), time.process_time()
        chunk = compute_chunk(table, levels, scorer, matcher, sensor_from_metadata(table.metadata),
                              seed=0, start=0, stop=len(table), batch_frames=4, progress=False)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        cache_module.frame_captures = record
    # Every candidate is recorded once through the capture model (frame_captures), before the
    # scorer and the matcher see it; both then read the same images.
    draws = clock.get("record", 0.0)
    stats = chunk.meta["stats"]
    k = len(levels)
    pairs = stats["pairs"]
    per_frame = cpu / args.frames
    result = {
        "image": f"{args.width}x{args.height}", "frames": args.frames, "levels": k,
        "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
        "pairs": pairs, "pairs_per_cpu_s": round(pairs / clock["score"], 1),
        "extractions": stats["extractions"], "naive_extractions": stats["naive_extractions"],
        "extraction_saving": round(stats["naive_extractions"] / stats["extractions"], 1),
        "cpu_s_by_part": {"sensor_recordings": round(draws, 2),
                          "utility_scorer": round(clock["utility"], 2),
                          "orb_encode": round(clock["encode"], 2),
                          "pair_scoring": round(clock["score"], 2)},
        "extrapolated_200_frames_cpu_s": round(per_frame * 200, 1),
        "extrapolated_200_frames_matching_only_cpu_s": round(
            200 / args.frames * (clock["encode"] + clock["score"] + draws), 1),
        "D_mean_by_level": [round(float(v), 3) for v in chunk.D.mean(axis=0)],
        "M_diag_mean_by_level": [round(float(v), 3)
                                 for v in np.diagonal(chunk.M, axis1=1, axis2=2).mean(0)],
    }
    print(json.dumps(result, indent=2))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
