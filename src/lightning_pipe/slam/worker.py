"""The child process of one ORB-SLAM3 run: ``python -m lightning_pipe.slam.worker JOB.json``.

It only feeds pre-rendered 8-bit frames to ``pyorbslam3`` and appends one line per frame to
``states.csv`` and, for frames tracked ``OK``, one TUM line (the camera-to-world pose the
tracker returned for that frame) to the trajectory — line-buffered, so a crash leaves
everything up to the last frame. Monocular tracking is paced: each frame takes at least
``pace_s`` of wall time, or the mapping thread falls behind and tracking degrades.

After the last frame the process ends with ``os._exit`` without ``shutdown()``: the per-frame
results are complete by then, and ORB-SLAM3's shutdown has aborted and hung here.

A job may list several ``repeats`` (each with its own ``states``, ``trajectory`` and
``done`` paths): the system is built once and tracks the frames once per repeat, with
``Slam.reset()`` between them, so a condition's repeats pay for the interpreter, imports and
vocabulary once (``bench/slam_one_process.py``: C and ATE within the repeat spread of
separate processes). Each repeat's ``done`` file appears when its loop ends, so a crash in
one repeat leaves the earlier ones complete.

The summary carries wall-clock stamps (``time.time()``) of the worker's phases (module start,
imports done, system built, loop done) so the runner can split a run's time into interpreter
start, imports, vocabulary load, tracking loop and exit. Quaternions are computed here in
numpy: importing scipy's Rotation costs the child about 0.7 s per run, and did so in the
middle of the paced loop (at the first tracked frame).
"""

from __future__ import annotations

import time

_T_START = time.time()  # before the heavy imports: the interpreter start is what precedes it

import json  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

STATES_HEADER = "frame_index,timestamp_s,state,tracked_points\n"


def rotation_to_quaternion(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) unit quaternion of a 3×3 rotation matrix, w ≥ 0 (Shepperd's method:
    divide by the largest of the four squared components, so it is stable everywhere)."""
    m = np.asarray(r, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    squares = np.array([1 + 2 * m[0, 0] - trace, 1 + 2 * m[1, 1] - trace,
                        1 + 2 * m[2, 2] - trace, 1 + trace])  # 4x², 4y², 4z², 4w²
    i = int(np.argmax(squares))
    q = np.empty(4)
    s = np.sqrt(max(squares[i], 0.0))
    q[i] = 0.5 * s
    s = 0.5 / s
    if i == 3:
        q[0], q[1], q[2] = (m[2, 1] - m[1, 2]) * s, (m[0, 2] - m[2, 0]) * s, (m[1, 0] - m[0, 1]) * s
    elif i == 0:
        q[1], q[2], q[3] = (m[0, 1] + m[1, 0]) * s, (m[0, 2] + m[2, 0]) * s, (m[2, 1] - m[1, 2]) * s
    elif i == 1:
        q[0], q[2], q[3] = (m[0, 1] + m[1, 0]) * s, (m[1, 2] + m[2, 1]) * s, (m[0, 2] - m[2, 0]) * s
    else:
        q[0], q[1], q[3] = (m[0, 2] + m[2, 0]) * s, (m[1, 2] + m[2, 1]) * s, (m[1, 0] - m[0, 1]) * s
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def _tum_line(t: float, pose_wc: np.ndarray) -> str:
    q = rotation_to_quaternion(np.asarray(pose_wc, dtype=np.float64)[:3, :3])
    x, y, z = np.asarray(pose_wc, dtype=np.float64)[:3, 3]
    return (f"{t:.9f} {x:.9f} {y:.9f} {z:.9f} "
            f"{q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}\n")


def repeat_outputs(job: dict) -> list[dict]:
    """The (states, trajectory, done) paths of each repeat a job asks for (one by default)."""
    if "repeats" in job:
        return list(job["repeats"])
    return [{k: job[k] for k in ("states", "trajectory", "done")}]


def _track(slam: object, pos: object, outputs: dict, left: np.ndarray,
           right: np.ndarray | None, stamps: np.ndarray, frame_index: np.ndarray,
           pace: float) -> dict:
    """Feed every frame once; the loop's timing summary."""
    track_ms = np.zeros(len(stamps))
    with open(outputs["states"], "w", buffering=1) as states, \
            open(outputs["trajectory"], "w", buffering=1) as trajectory:
        states.write(STATES_HEADER)
        loop_start = time.perf_counter()
        for i, t in enumerate(stamps):
            began = time.perf_counter()
            image = np.ascontiguousarray(left[i])
            if right is None:
                result = slam.track_monocular(image, float(t))  # type: ignore[attr-defined]
            else:
                result = slam.track_stereo(  # type: ignore[attr-defined]
                    image, np.ascontiguousarray(right[i]), float(t))
            took = time.perf_counter() - began
            track_ms[i] = 1000.0 * took
            state = result.state
            states.write(f"{int(frame_index[i])},{float(t):.9f},{state.name},"
                         f"{int(result.num_tracked_points)}\n")
            if state == pos.TrackingState.OK and result.pose_wc is not None:  # type: ignore[attr-defined]
                trajectory.write(_tum_line(float(t), result.pose_wc))
            if took < pace:
                time.sleep(pace - took)
        loop_s = time.perf_counter() - loop_start
    return {"frames_fed": int(len(stamps)), "t_loop_end": time.time(),
            "loop_s": round(loop_s, 3), "track_ms_mean": round(float(track_ms.mean()), 2),
            "track_ms_p95": round(float(np.percentile(track_ms, 95)), 2),
            "track_ms_max": round(float(track_ms.max()), 2),
            "frames_slower_than_pace": int((track_ms > 1000.0 * pace).sum()) if pace else None}


def _write_done(path: str, summary: dict) -> None:
    tmp = Path(path).with_suffix(".part")
    tmp.write_text(json.dumps(summary))
    os.replace(tmp, path)


def run(job: dict, niceness: int | None = None) -> object:
    """Track every frame once per repeat (reset between); returns the (running) system."""
    import pyorbslam3 as pos

    imported = time.time()
    left = np.load(job["left"], mmap_mode="r")
    right = np.load(job["right"], mmap_mode="r") if job.get("right") else None
    stamps = np.load(job["timestamps"])
    frame_index = np.load(job["frame_index"])
    pace = float(job["pace_s"])
    sensor = pos.Sensor.STEREO if right is not None else pos.Sensor.MONOCULAR
    loaded = time.perf_counter()
    slam = pos.Slam(job["vocab"], job["settings"], sensor, use_viewer=False)
    load_s = time.perf_counter() - loaded
    outputs = repeat_outputs(job)
    for position, out in enumerate(outputs):
        reset_s = 0.0
        if position:
            began = time.perf_counter()
            slam.reset()
            reset_s = time.perf_counter() - began
        summary = _track(slam, pos, out, left, right, stamps, frame_index, pace)
        summary.update({"vocab_load_s": round(load_s, 3) if position == 0 else 0.0,
                        "reset_s": round(reset_s, 3), "position": position,
                        "repeats_in_process": len(outputs), "t_start": _T_START,
                        "t_imported": imported, "niceness": niceness, "t_done": time.time()})
        _write_done(out["done"], summary)
    return slam


# Niceness the engine asks for. Monocular ORB-SLAM3 is paced in real time, so the frames
# it keeps depend on whether its tracking and mapping threads get the CPU when they need
# it: the same relit run of tunnel_in tracked 44 % of frames beside heavy jobs and 98 % on an
# idle machine. A raised priority (threads inherit it: set before the engine starts them)
# lets the paced run take the CPU first while CPU-bound jobs beside it yield; a run uses
# less than one core, so it starves nothing. Unprivileged users cannot raise priority:
# the run then goes on at the normal one, and the status says so.
SLAM_NICE = -10


def raise_priority(nice: int = SLAM_NICE) -> int | None:
    """Set this process's niceness to ``nice``; the niceness now in force, None if refused."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except (PermissionError, OSError):
        return None
    return os.getpriority(os.PRIO_PROCESS, 0)


def main(argv: list[str]) -> int:
    job = json.loads(Path(argv[1]).read_text())
    niceness = raise_priority()
    # Hold the system: letting it be collected would run ORB-SLAM3's shutdown.
    _system = run(job, niceness)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":  # pragma: no cover - runs as a child process
    main(sys.argv)
