"""Benchmark: the oracle's DP on T = 10^6 frames, K = 11 levels, against a copy of its input.

The floor of the DP is reading the T·K² pairwise costs once, so the compiled kernel is timed
against copying its own input (unary + pairwise, float32) in the same run: ``np.copy``
(allocates, so it pays the page faults of fresh memory, like any consumer of a new array) and
``np.copyto`` into a buffer touched beforehand (pure memory bandwidth, the stricter floor).
Each is the best of ``--repeats`` runs; the kernel's one-time compile (or cache load) is
timed apart. The goal is kernel / copy ≤ 2. The numpy fallback is timed once beside it.

The Python loop (the textbook recurrence written with plain loops over k and l) is timed on
a prefix of ``--loop-frames`` frames and extrapolated linearly to T (its cost per step is
constant); both solvers are checked to agree on that prefix.

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_oracle.py [--frames 1000000] [--repeats 3]
        [--out FILE]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from lightning_pipe.oracle.dp import (  # noqa: E402
    kernel_available,
    optimal_schedule,
    schedule_energy,
)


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
    ap.add_argument("--repeats", type=int, default=3, help="best of N for the kernel and copies")
    ap.add_argument("--out", help="also write the results as JSON here")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    t_len, k = args.frames, args.levels
    unary = rng.random((t_len, k), dtype=np.float32)
    pairwise = rng.random((t_len - 1, k, k), dtype=np.float32)

    result: dict = {"frames": t_len, "levels": k,
                    "inputs_MB": round((unary.nbytes + pairwise.nbytes) / 2**20),
                    "kernel_available": kernel_available()}

    def best_of(fn) -> tuple[float, float]:
        walls, cpus = [], []
        for _ in range(args.repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            fn()
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
        return min(walls), min(cpus)

    # the copy floor: allocate-and-copy, and copy into buffers already touched
    copy_wall, _ = best_of(lambda: (unary.copy(), pairwise.copy()))
    dst = [np.ones_like(unary), np.ones_like(pairwise)]
    copyto_wall, _ = best_of(lambda: (np.copyto(dst[0], unary), np.copyto(dst[1], pairwise)))
    dst.clear()
    result["copy_wall_s"] = round(copy_wall, 4)
    result["copyto_wall_s"] = round(copyto_wall, 4)

    if kernel_available():
        tiny = (unary[:3], pairwise[:2])
        wall = time.perf_counter()
        optimal_schedule(*tiny, backend="numba")  # compile, or load numba's on-disk cache
        result["kernel_first_call_s"] = round(time.perf_counter() - wall, 3)
        out: list = []
        dp_wall, dp_cpu = best_of(lambda: out.append(optimal_schedule(unary, pairwise,
                                                                       backend="numba")))
        indices, energy = out[-1]
        assert abs(schedule_energy(indices, unary, pairwise) - energy) < 1e-6 * max(1.0, abs(energy))
        result.update({"dp_wall_s": round(dp_wall, 4), "dp_cpu_s": round(dp_cpu, 4),
                       "dp_cpu_us_per_step": round(1e6 * dp_cpu / (t_len - 1), 4),
                       "dp_over_copy": round(dp_wall / copy_wall, 2),
                       "dp_over_copyto": round(dp_wall / copyto_wall, 2)})
    wall, cpu = time.perf_counter(), time.process_time()
    np_indices, np_energy = optimal_schedule(unary, pairwise, backend="numpy")
    np_wall, np_cpu = time.perf_counter() - wall, time.process_time() - cpu
    result["numpy_fallback"] = {"wall_s": round(np_wall, 3), "cpu_s": round(np_cpu, 3),
                                "over_copy": round(np_wall / copy_wall, 1)}
    if kernel_available():
        result["numpy_fallback"]["same_schedule_and_energy_as_kernel"] = bool(
            np.array_equal(np_indices, indices) and np_energy == energy)
        result["numpy_fallback"]["kernel_speedup"] = round(np_wall / dp_wall, 1)
    else:
        dp_cpu = np_cpu
    del np_indices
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
