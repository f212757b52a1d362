"""Benchmark: the oracle's DP on T = 10^6 frames, K = 11 levels, against a per-step Python loop.

The Python loop (the textbook recurrence written with plain loops over k and l) is timed on
a prefix of ``--loop-frames`` frames and extrapolated linearly to T (its cost per step is
constant); both solvers are checked to agree on that prefix.

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_oracle.py [--frames 1000000] [--out FILE]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from lightning_pipe.oracle.dp import optimal_schedule, schedule_energy  # noqa: E402


def indexed_loop_schedule(unary: np.ndarray, pairwise: np.ndarray) -> tuple[list[int], float]:
    """The same recurrence indexing the numpy arrays element by element (the most literal)."""
    t_len, k_len = unary.shape
    prefix = unary[0].astype(np.float64)
    back = np.empty((t_len - 1, k_len), np.int64)
    for t in range(t_len - 1):
        new = np.empty(k_len)
        for k in range(k_len):
            best_l, best = 0, prefix[0] + pairwise[t, 0, k]
            for l_ in range(1, k_len):
                c = prefix[l_] + pairwise[t, l_, k]
                if c < best:
                    best_l, best = l_, c
            new[k] = best + unary[t + 1, k]
            back[t, k] = best_l
        prefix = new
    k = int(prefix.argmin())
    energy = float(prefix[k])
    path = [k]
    for t in range(t_len - 2, -1, -1):
        k = int(back[t, k])
        path.append(k)
    return path[::-1], energy


def python_loop_schedule(unary: np.ndarray, pairwise: np.ndarray) -> tuple[list[int], float]:
    """The recurrence F_t(k) = U_t(k) + min_l F_t-1(l) + V(l, k), one scalar at a time."""
    t_len, k_len = unary.shape
    prefix = [float(v) for v in unary[0]]
    back = []
    for t in range(t_len - 1):
        v = pairwise[t].tolist()
        u = unary[t + 1].tolist()
        new, ptr = [], []
        for k in range(k_len):
            best_l, best = 0, prefix[0] + v[0][k]
            for l_ in range(1, k_len):
                c = prefix[l_] + v[l_][k]
                if c < best:
                    best_l, best = l_, c
            new.append(best + u[k])
            ptr.append(best_l)
        prefix = new
        back.append(ptr)
    k = min(range(k_len), key=prefix.__getitem__)
    energy = prefix[k]
    path = [k]
    for ptr in reversed(back):
        k = ptr[k]
        path.append(k)
    return path[::-1], energy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--levels", type=int, default=11)
    ap.add_argument("--loop-frames", type=int, default=20_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="also write the results as JSON here")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    t_len, k = args.frames, args.levels
    unary = rng.random((t_len, k), dtype=np.float32)
    pairwise = rng.random((t_len - 1, k, k), dtype=np.float32)

    wall, cpu = time.perf_counter(), time.process_time()
    indices, energy = optimal_schedule(unary, pairwise)
    dp_wall, dp_cpu = time.perf_counter() - wall, time.process_time() - cpu
    assert abs(schedule_energy(indices, unary, pairwise) - energy) < 1e-6 * max(1.0, abs(energy))
    result = {"frames": t_len, "levels": k,
              "inputs_MB": round((unary.nbytes + pairwise.nbytes) / 2**20),
              "dp_wall_s": round(dp_wall, 3), "dp_cpu_s": round(dp_cpu, 3),
              "dp_cpu_us_per_step": round(1e6 * dp_cpu / (t_len - 1), 3)}
    n = min(args.loop_frames, t_len)
    sub_indices, sub_energy = optimal_schedule(unary[:n], pairwise[:n - 1])
    for name, loop, frames in (("list_loop", python_loop_schedule, n),
                               ("indexed_loop", indexed_loop_schedule, max(2, n // 10))):
        cpu = time.process_time()
        path, loop_energy = loop(unary[:frames], pairwise[:frames - 1])
        loop_cpu = time.process_time() - cpu
        ref_indices, ref_energy = optimal_schedule(unary[:frames], pairwise[:frames - 1])
        assert abs(loop_energy - ref_energy) < 1e-6 * max(1.0, abs(ref_energy))
        full = loop_cpu * (t_len - 1) / max(frames - 1, 1)
        result[name] = {"frames_timed": frames, "cpu_s_timed": round(loop_cpu, 3),
                        "cpu_s_extrapolated_to_T": round(full, 1),
                        "speedup_of_dp": round(full / dp_cpu, 1),
                        "same_schedule": path == ref_indices.tolist()}
    del sub_indices, sub_energy
    print(json.dumps(result, indent=2))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
