"""The child process of one ORB-SLAM3 run: ``python -m lightning_pipe.slam.worker JOB.json``.

It only feeds pre-rendered 8-bit frames to ``pyorbslam3`` and appends one line per frame to
``states.csv`` and, for frames tracked ``OK``, one TUM line (the camera-to-world pose the
tracker returned for that frame) to the trajectory — line-buffered, so a crash leaves
everything up to the last frame. Monocular tracking is paced: each frame takes at least
``pace_s`` of wall time, or the mapping thread falls behind and tracking degrades.

After the last frame the process ends with ``os._exit`` without ``shutdown()``: the per-frame
results are complete by then, and ORB-SLAM3's shutdown has aborted and hung here.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

STATES_HEADER = "frame_index,timestamp_s,state,tracked_points\n"


def _tum_line(t: float, pose_wc: np.ndarray) -> str:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(pose_wc, dtype=np.float64)[:3, :3]).as_quat()
    x, y, z = np.asarray(pose_wc, dtype=np.float64)[:3, 3]
    return (f"{t:.9f} {x:.9f} {y:.9f} {z:.9f} "
            f"{q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}\n")


def run(job: dict) -> tuple[dict, object]:
    """Track every frame; returns the timing summary and the (still running) system."""
    import pyorbslam3 as pos

    left = np.load(job["left"], mmap_mode="r")
    right = np.load(job["right"], mmap_mode="r") if job.get("right") else None
    stamps = np.load(job["timestamps"])
    frame_index = np.load(job["frame_index"])
    pace = float(job["pace_s"])
    sensor = pos.Sensor.STEREO if right is not None else pos.Sensor.MONOCULAR
    loaded = time.perf_counter()
    slam = pos.Slam(job["vocab"], job["settings"], sensor, use_viewer=False)
    load_s = time.perf_counter() - loaded
    track_ms = np.zeros(len(stamps))
    with open(job["states"], "w", buffering=1) as states, \
            open(job["trajectory"], "w", buffering=1) as trajectory:
        states.write(STATES_HEADER)
        loop_start = time.perf_counter()
        for i, t in enumerate(stamps):
            began = time.perf_counter()
            image = np.ascontiguousarray(left[i])
            if right is None:
                result = slam.track_monocular(image, float(t))
            else:
                result = slam.track_stereo(image, np.ascontiguousarray(right[i]), float(t))
            took = time.perf_counter() - began
            track_ms[i] = 1000.0 * took
            state = result.state
            states.write(f"{int(frame_index[i])},{float(t):.9f},{state.name},"
                         f"{int(result.num_tracked_points)}\n")
            if state == pos.TrackingState.OK and result.pose_wc is not None:
                trajectory.write(_tum_line(float(t), result.pose_wc))
            if took < pace:
                time.sleep(pace - took)
        loop_s = time.perf_counter() - loop_start
    summary = {"frames_fed": int(len(stamps)), "vocab_load_s": round(load_s, 3),
            "loop_s": round(loop_s, 3), "track_ms_mean": round(float(track_ms.mean()), 2),
            "track_ms_p95": round(float(np.percentile(track_ms, 95)), 2),
            "track_ms_max": round(float(track_ms.max()), 2),
            "frames_slower_than_pace": int((track_ms > 1000.0 * pace).sum()) if pace else None}
    return summary, slam


def main(argv: list[str]) -> int:
    job = json.loads(Path(argv[1]).read_text())
    # Hold the system: letting it be collected would run ORB-SLAM3's shutdown.
    summary, _system = run(job)
    tmp = Path(job["done"]).with_suffix(".part")
    tmp.write_text(json.dumps(summary))
    os.replace(tmp, job["done"])
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":  # pragma: no cover - runs as a child process
    main(sys.argv)
