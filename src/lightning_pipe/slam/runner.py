"""One SLAM run of one condition: frames in, ``results/slam/{seq}/{sched}/run{r}/`` out.

The run directory holds ``trajectory.tum`` (camera-to-world poses of the frames the tracker
reported ``OK``, as it reported them at that frame), ``states.csv`` (one row per frame fed:
``frame_index, timestamp_s, state, tracked_points``), ``status.json`` and ``backend.log``
(everything the engine printed), plus the engine's settings file. The directory appears
atomically. A crash, abort, hang or timeout of the engine is a *failed run in the results*
(``ok: false`` with the reason; partial states and trajectory kept); only bad input or bad
parameters raise, before anything is written.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import shlex
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe import __version__
from lightning_pipe.atomic import atomic_path
from lightning_pipe.capture import recording_seed
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.slam.process import clean_stale_temporaries, log_tail, run_with_timeout
from lightning_pipe.slam.rendered import (
    RenderedFrames,
    open_rendered,
    render_cameras,
    render_frames,
)
from lightning_pipe.slam.settings import pace_seconds, write_orbslam3_settings
from lightning_pipe.slam.sources import FrameSource
from lightning_pipe.slam.vocabulary import check_vocabulary_file
from lightning_pipe.slam.worker import STATES_HEADER
from lightning_pipe.trajectory import read_tum

log = logging.getLogger(__name__)

WORK_DIR = "_work"     # scratch inside the temporary run directory, removed before publishing
WORKER_ARGV = (sys.executable, "-m", "lightning_pipe.slam.worker")   # + job.json


def default_timeout_s(n_frames: int) -> float:
    """A hang-catching limit well above a paced run's length (60 s + 0.5 s per frame)."""
    return 60.0 + 0.5 * n_frames


def _complete_lines(path: Path, header: str | None = None) -> int:
    """Cut a file written by a crashed process back to its last full line; count data lines."""
    if not path.exists():
        path.write_text(header or "")
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        data = data[: data.rfind(b"\n") + 1]
        path.write_bytes(data)
    if header and not data.startswith(header.encode()):
        path.write_text(header + data.decode(errors="replace"))
        data = path.read_bytes()
    lines = [ln for ln in data.decode(errors="replace").splitlines() if ln.strip()]
    return len(lines) - (1 if header else 0)


def _count_ok(states_csv: Path) -> int:
    lines = states_csv.read_text().splitlines()[1:]
    return sum(1 for ln in lines if ln.split(",")[2:3] == ["OK"])


def _source_record(source: FrameSource) -> dict[str, Any]:
    return {"kind": source.kind, "path": str(source.path),
            "schedule": str(source.schedule_path) if source.schedule_path else None,
            "frames": len(source), "height": source.height, "width": source.width,
            "light_mean": float(np.mean(source.levels)) if len(source) else None}


def _check_mode(source: FrameSource, params: Mapping[str, Any]) -> float | None:
    """The stereo baseline when the run is stereo (InputError when the input cannot be)."""
    if params["mode"] != "stereo":
        return None
    if not source.stereo:
        raise InputError(source.path, "stereo mode needs right-camera images; this table has "
                                      "none (set slam.mode: mono)")
    if source.baseline_m is None:
        raise InputError(source.path, "stereo mode needs metadata baseline_m")
    return source.baseline_m


def capture_noise_seed(source: FrameSource, params: Mapping[str, Any]) -> int | None:
    """Seed of the capture noise a run records relit frames with (None: none drawn).

    It is the one capture model's (seed, frame, level) draw, the same for every repeat and
    for the score caches: repeats differ only by the engine's threads.
    """
    if params["sensor_noise"] and source.kind == "decomposition":
        return recording_seed(int(params["seed"]), source.metadata)
    return None


def render_condition(source: FrameSource, out_dir: str | Path, params: Mapping[str, Any]
                     ) -> RenderedFrames:
    """Render the frames every repeat of this condition sees (``slam-render``)."""
    stereo = _check_mode(source, params) is not None
    return render_frames(source, out_dir, stereo, capture_noise_seed(source, params))


def _prepared(source: FrameSource, params: Mapping[str, Any], vocab: str | Path | None,
              rendered: str | Path | None
              ) -> tuple[float | None, int | None, RenderedFrames | None, float]:
    """Checks before anything is written: (stereo baseline, capture-noise seed, the
    pre-rendered frames if any, the timeout of one run)."""
    baseline = _check_mode(source, params)
    noise_seed = capture_noise_seed(source, params)
    frames = None if rendered is None else open_rendered(rendered, source, baseline is not None,
                                                          noise_seed)
    if params["backend"] == "orbslam3":
        if vocab is None:
            raise ConfigError("slam.vocabulary", "the orbslam3 backend needs a vocabulary file")
        check_vocabulary_file(vocab)
    timeout = params["timeout_s"] if params["timeout_s"] is not None \
        else default_timeout_s(len(source))
    return baseline, noise_seed, frames, float(timeout)


def _initial_status(source: FrameSource, params: Mapping[str, Any], repeat: int,
                    timeout: float, noise_seed: int | None) -> dict[str, Any]:
    # The capture noise's seed is the one random choice a run makes; it is the same for
    # every repeat (repeats differ by the engine's threads only), so it is recorded as is.
    return {"ok": False, "reason": "", "backend": params["backend"], "mode": params["mode"],
            "repeat": int(repeat), "capture_noise_seed": noise_seed,
            "timeout_s": float(timeout), "sensor_noise": bool(params["sensor_noise"]),
            "input": _source_record(source), "package_version": __version__}


def _log_status(params: Mapping[str, Any], source: FrameSource, status: Mapping[str, Any]
                ) -> None:
    level = logging.INFO if status["ok"] else logging.WARNING
    log.log(level, "%s run %d: %s (%d/%d frames OK, %.1f s)", params["backend"],
            status["repeat"], status["reason"], status.get("frames_ok", 0), len(source),
            status["total_s"])


def run_slam(source: FrameSource, out_dir: str | Path, params: Mapping[str, Any],
             repeat: int = 0, vocab: str | Path | None = None,
             rendered: str | Path | None = None) -> dict[str, Any]:
    """Run the configured backend once; returns the status written to ``status.json``.

    ``rendered``: a directory from :func:`render_condition` for this source and settings
    (checked), so that repeats do not render the same frames again.
    """
    return _run_in_one_process(source, [out_dir], params, [repeat], vocab, rendered)[0]


def run_slam_repeats(source: FrameSource, out_dirs: Sequence[str | Path],
                     params: Mapping[str, Any], repeats: Sequence[int],
                     vocab: str | Path | None = None, rendered: str | Path | None = None,
                     one_process: bool = True) -> list[dict[str, Any]]:
    """Several repeats of one condition in one ORB-SLAM3 process; their statuses, in order.

    Each ``out_dirs[i]`` is the run directory that :func:`run_slam` would write for
    ``repeats[i]`` (same files, same status keys, plus ``one_process`` and
    ``engine_attempt``); they appear atomically, together. The system is built once and
    reset between repeats, which saves each later repeat the interpreter, imports and
    vocabulary (``bench/slam_one_process.py``: 0.78-0.83x the seconds per repeat, C and ATE
    within the repeat spread). A crash or timeout fails the repeat it happened in, as it
    would a separate run; the repeats not yet started then run in a fresh process. The
    process's time limit is the sum of its repeats' limits. With ``one_process`` false, or
    another backend, each repeat is a :func:`run_slam` of its own.
    """
    if len(out_dirs) != len(repeats):
        raise ValueError("one run directory per repeat")
    if not one_process or params["backend"] != "orbslam3" or len(out_dirs) < 2:
        return [run_slam(source, d, params, repeat=r, vocab=vocab, rendered=rendered)
                for d, r in zip(out_dirs, repeats, strict=True)]
    return _run_in_one_process(source, out_dirs, params, repeats, vocab, rendered)


def _run_in_one_process(source: FrameSource, out_dirs: Sequence[str | Path],
                        params: Mapping[str, Any], repeats: Sequence[int],
                        vocab: str | Path | None, rendered: str | Path | None
                        ) -> list[dict[str, Any]]:
    """The runs of ``repeats`` in one engine process (an external backend: one run only),
    each written atomically to its directory with its ``status.json``."""
    baseline, noise_seed, frames, timeout = _prepared(source, params, vocab, rendered)
    started = time.perf_counter()
    for d in out_dirs:
        clean_stale_temporaries(d)  # left by runs killed outright (SIGKILL, OOM)
    statuses = [_initial_status(source, params, r, timeout, noise_seed) for r in repeats]
    with contextlib.ExitStack() as stack:
        tmps = [stack.enter_context(atomic_path(d, record="status.json")) for d in out_dirs]
        for tmp in tmps:
            tmp.mkdir(parents=True)
        work = tmps[0] / WORK_DIR
        work.mkdir()
        began = time.perf_counter()
        if frames is None:
            frames = render_cameras(source, work, baseline is not None, noise_seed)
        else:
            for status in statuses:
                status["rendered"] = str(rendered)
        for status in statuses:
            status["render_s"] = round(time.perf_counter() - began, 3)
        if params["backend"] != "orbslam3":
            if len(out_dirs) != 1:
                raise ValueError("an external backend runs one repeat per process")
            name = "lp_" + hashlib.sha1(str(Path(out_dirs[0]).resolve()).encode()).hexdigest()[:12]
            statuses[0].update(_run_external(source, tmps[0], work, params, frames, timeout,
                                             name))
            statuses[0]["total_s"] = round(time.perf_counter() - started, 3)
        else:
            assert vocab is not None  # checked by _prepared for this backend
            _run_attempts(source, tmps, work, Path(vocab), params, baseline, frames, timeout,
                          statuses, repeats, started)
        shutil.rmtree(work)
        for tmp, status in zip(tmps, statuses, strict=True):
            (tmp / "status.json").write_text(json.dumps(status, indent=2) + "\n")
    for status in statuses:
        _log_status(params, source, status)
    return statuses


def _run_attempts(source: FrameSource, tmps: Sequence[Path], work: Path, vocab: Path,
                  params: Mapping[str, Any], baseline: float | None, frames: RenderedFrames,
                  timeout: float, statuses: Sequence[dict[str, Any]], repeats: Sequence[int],
                  started: float) -> None:
    """Engine processes until every run has a result: the repeats a process never began
    run in the next one. Fills ``statuses`` in place."""
    pending = list(range(len(tmps)))
    attempt = 0
    stalled_before: set[int] = set()
    while pending:  # each pass gives a result to its first pending repeat, or (once per
        # repeat) to none, when it stalled: this ends
        attempt_dir = work / f"attempt{attempt}"
        attempt_dir.mkdir()
        results, stalled = _run_orbslam3(source, [tmps[i] for i in pending], attempt_dir,
                                         vocab, params, baseline, frames, timeout)
        if stalled is not None and pending[stalled] not in stalled_before:
            # The engine hung (no frame for stall_s): an engine failure, not lost tracking,
            # so the run it was on gets one fresh process (the frames are the same).
            i = pending[stalled]
            stalled_before.add(i)
            hung = results[stalled]
            log.warning("repeat %d: %s; running it again in a fresh process", repeats[i],
                        hung["reason"] if hung is not None else "stalled")
            _clear_run(tmps[i])
            results[stalled] = None
        unstarted = []
        for i, result in zip(pending, results, strict=True):
            if result is None:
                unstarted.append(i)
                continue
            if i in stalled_before:
                result["stalled_before"] = True
            statuses[i].update(result)
            statuses[i]["total_s"] = round(time.perf_counter() - started, 3)
            if len(tmps) > 1:
                statuses[i]["engine_attempt"] = attempt
        if unstarted:
            log.warning("the engine stopped before repeats %s; running them in a fresh "
                        "process", [repeats[i] for i in unstarted])
        pending, attempt = unstarted, attempt + 1


def worker_phases(timing: Mapping[str, Any], spawned: float, ended: float) -> dict[str, float]:
    """Where the child's wall time went, from its phase stamps (all ``time.time()``).

    ``start``: spawn → worker module running (interpreter + package import); ``imports``:
    numpy, pyorbslam3; ``vocab_load``: building the system (vocabulary parse + threads);
    ``loop``: the paced tracking loop; ``exit``: last frame → process gone (summary, exit).
    """
    stamps = ("t_start", "t_imported", "t_loop_end", "t_done")
    if not all(k in timing for k in stamps):
        return {}
    load = float(timing.get("vocab_load_s", 0.0))
    loop = float(timing.get("loop_s", 0.0))
    return {"start": round(timing["t_start"] - spawned, 3),
            "imports": round(timing["t_imported"] - timing["t_start"], 3),
            "vocab_load": round(load, 3),
            "setup_other": round(timing["t_loop_end"] - timing["t_imported"] - load - loop, 3),
            "loop": round(loop, 3),
            "exit": round(ended - timing["t_loop_end"], 3)}


def _clear_run(run_dir: Path) -> None:
    """Empty a run directory of what a killed attempt tracked (its next attempt starts anew;
    the engine's log is kept, and the next attempt's is appended to it)."""
    for name in ("states.csv", "trajectory.tum"):
        (run_dir / name).unlink(missing_ok=True)


def _states_progress(outputs: Sequence[Mapping[str, str]]) -> tuple[int, ...]:
    """Bytes of every repeat's states file and done marker: grows with each frame tracked."""
    sizes = []
    for out in outputs:
        for key in ("states", "done"):
            try:
                sizes.append(Path(out[key]).stat().st_size)
            except FileNotFoundError:
                sizes.append(-1)
    return tuple(sizes)


def _run_orbslam3(source: FrameSource, run_dirs: Sequence[Path], work: Path, vocab: Path,
                  params: Mapping[str, Any], baseline: float | None,
                  frames: RenderedFrames, timeout: float
                  ) -> tuple[list[dict[str, Any] | None], int | None]:
    """One engine process tracking the frames once per run directory (reset between); each
    run's result, or None for a run the process never started (it ended before), and the
    position of the run it was on if it was killed for stalling (``slam.stall_s``)."""
    fps = int(params["fps"]) if params["fps"] is not None else source.fps()
    for run_dir in run_dirs:
        write_orbslam3_settings(run_dir / "orbslam3.yaml", source.intrinsics, source.width,
                                source.height, fps, params, baseline_m=baseline)
    left, right = frames.left, frames.right
    np.save(work / "timestamps.npy", source.timestamps_ns.astype(np.float64) * 1e-9)
    np.save(work / "frame_index.npy", source.frame_index.astype(np.int64))
    outputs = [{"states": str(d / "states.csv"), "trajectory": str(d / "trajectory.tum"),
                "done": str(work / f"done{i}.json")} for i, d in enumerate(run_dirs)]
    pace = pace_seconds(params)
    job: dict[str, Any] = {
        "vocab": str(vocab.resolve()), "settings": str((run_dirs[0] / "orbslam3.yaml").resolve()),
        "left": str(left), "right": str(right) if right else None,
        "timestamps": str(work / "timestamps.npy"),
        "frame_index": str(work / "frame_index.npy"), "pace_s": pace}
    if len(run_dirs) == 1:
        job.update(outputs[0])
    else:
        job["repeats"] = outputs
    job_path = work / "job.json"
    job_path.write_text(json.dumps(job))
    logfile = run_dirs[0] / "backend.log"
    spawned = time.time()
    outcome = run_with_timeout([*WORKER_ARGV, str(job_path)], logfile,
                               timeout * len(run_dirs), env={"OMP_NUM_THREADS": "1"},
                               progress=lambda: _states_progress(outputs),
                               stall_s=params["stall_s"])
    ended = time.time()
    for run_dir in run_dirs[1:]:
        shutil.copyfile(logfile, run_dir / "backend.log")
    results: list[dict[str, Any] | None] = []
    failed = False
    stalled: int | None = None
    for i, (run_dir, out) in enumerate(zip(run_dirs, outputs, strict=True)):
        done = Path(out["done"])
        states, trajectory = Path(out["states"]), Path(out["trajectory"])
        if failed or (i and not states.exists()):
            if not failed and outcome.stalled_s is not None:
                stalled = i  # it hung between repeats, on this one, before its first frame
            results.append(None)  # the process ended before this repeat began
            failed = True
            continue
        fed = _complete_lines(states, STATES_HEADER)
        _complete_lines(trajectory)
        # one run: finished when its loop ended and the process exited cleanly; several:
        # each repeat whose loop ended is finished, whatever became of a later one
        if not (done.exists() and (outcome.ok or len(run_dirs) > 1)):
            result = _result(source, run_dir, False,
                             f"{outcome.describe()} after {fed} of {len(source)} frames",
                             outcome, fed, vocab, pace, fps)
            result["log_tail"] = log_tail(logfile)
            if outcome.stalled_s is not None:
                stalled = i
            failed = True
        else:
            result = _result(source, run_dir, True, "finished", outcome, fed, vocab, pace, fps)
            result["timing"] = json.loads(done.read_text())
            if result["timing"].get("position", 0) == 0:
                result["phases_s"] = worker_phases(result["timing"], spawned, ended)
        if len(run_dirs) > 1:
            result["one_process"] = {"repeats": len(run_dirs), "position": i}
        results.append(result)
    return results, stalled


def _result(source: FrameSource, run_dir: Path, ok: bool, reason: str, outcome: Any,
            fed: int, vocab: Path, pace: float, fps: int) -> dict[str, Any]:
    return {
        "ok": ok, "reason": reason, "wall_s": round(outcome.wall_s, 3),
        "frames_total": len(source), "frames_fed": fed,
        "frames_ok": _count_ok(run_dir / "states.csv"),
        "pace_ms": round(1000.0 * pace, 3), "fps_setting": fps,
        "vocabulary": str(vocab), "per_frame_states": True,
        "trajectory_poses": "per-frame camera-to-world pose returned by track_*() for "
                            "frames with state OK (map of that moment, not re-optimised)",
    }


def _format_template(template: str, values: Mapping[str, str]) -> str:
    try:
        return template.format(**values)
    except (KeyError, IndexError, ValueError) as exc:
        raise ConfigError("slam.external", f"bad placeholder in '{template}' ({exc}); "
                          f"known: {', '.join('{' + k + '}' for k in values)}") from exc


def _run_external(source: FrameSource, run_dir: Path, work: Path, params: Mapping[str, Any],
                  frames: RenderedFrames, timeout: float, name: str) -> dict[str, Any]:
    """An engine that reads an image folder + calibration YAML and writes a TUM file.

    The image folder's name (``{name}``, which MASt3R-SLAM uses for ``logs/{name}.txt``) is
    unique per run directory, so parallel runs in one engine checkout do not collide; the
    engine's own trajectory file is moved into the run as ``backend_trajectory.txt``.
    """
    import cv2

    ext = params["external"]
    images = work / name
    calib = work / "intrinsics.yaml"
    values = {"images": str(images.resolve()), "calib": str(calib.resolve()),
              "name": name, "out": str(work.resolve()), "work": str(work.resolve())}
    argv = [_format_template(token, values) for token in shlex.split(ext["command"])]
    cwd = Path(ext["cwd"]) if ext["cwd"] else work
    if not cwd.is_dir():
        raise ConfigError("slam.external.cwd", f"{cwd} is not a directory")
    produced = Path(_format_template(ext["trajectory"], values))
    if not produced.is_absolute():
        produced = cwd / produced
    if produced.exists():
        produced.unlink()        # a stale file from an earlier run must not pass as this one's
    images.mkdir()
    began = time.perf_counter()
    for row, img in enumerate(np.load(frames.left, mmap_mode="r")):
        cv2.imwrite(str(images / f"{row:06d}.png"), np.asarray(img))
    render_s = time.perf_counter() - began
    intr = source.intrinsics
    calib.write_text(f"width: {source.width}\nheight: {source.height}\n"
                     f"calibration: [{intr['fx']}, {intr['fy']}, {intr['cx']}, {intr['cy']}]\n")
    logfile = run_dir / "backend.log"
    try:
        outcome = run_with_timeout(argv, logfile, timeout, cwd=cwd,
                                   env={str(k): str(v) for k, v in ext["env"].items()})
    except OSError as exc:
        raise ConfigError("slam.external.command", f"cannot start {argv[0]} ({exc})") from exc
    stamps_s = source.timestamps_ns.astype(np.float64) * 1e-9
    poses_at: dict[int, np.ndarray] = {}
    problem = None
    if produced.exists():
        kept = run_dir / "backend_trajectory.txt"
        shutil.move(produced, kept)
        try:
            t, poses = read_tum(kept)
            poses_at = _match_external_times(t, poses, stamps_s, ext)
        except InputError as exc:
            problem = f"unreadable trajectory ({exc.problem})"
    else:
        problem = f"wrote no trajectory at {produced}"
    rows = [STATES_HEADER]
    tum = []
    for i, t in enumerate(stamps_s):
        has = i in poses_at
        rows.append(f"{int(source.frame_index[i])},{t:.9f},"
                    f"{'EXTERNAL_POSE' if has else 'EXTERNAL_NO_POSE'},\n")
        if has:
            tum.append(f"{t:.9f} " + " ".join(f"{v:.9f}" for v in poses_at[i]) + "\n")
    (run_dir / "states.csv").write_text("".join(rows))
    (run_dir / "trajectory.tum").write_text("".join(tum))
    ok = outcome.ok and problem is None
    reason = "finished" if ok else (outcome.describe() if not outcome.ok else problem)
    result: dict[str, Any] = {
        "ok": ok, "reason": reason, "wall_s": round(outcome.wall_s, 3),
        "render_s": round(render_s, 3), "frames_total": len(source),
        "frames_fed": len(source), "frames_ok": len(poses_at), "command": argv,
        "per_frame_states": False,
        "trajectory_poses": "poses the external engine wrote (often keyframes only)",
    }
    if not ok:
        result["log_tail"] = log_tail(logfile)
    return result


def _match_external_times(t: np.ndarray, poses: np.ndarray, stamps_s: np.ndarray,
                          ext: Mapping[str, Any]) -> dict[int, np.ndarray]:
    """Frame position of each pose the engine wrote (its clock may be index / fps)."""
    if ext["timestamps"] == "index_fps":
        position = np.rint(t * float(ext["fps"])).astype(np.int64)
    else:
        nearest = np.clip(np.searchsorted(stamps_s, t), 1, max(len(stamps_s) - 1, 1))
        lower = np.clip(nearest - 1, 0, len(stamps_s) - 1)
        nearest = np.clip(nearest, 0, len(stamps_s) - 1)
        pick = np.where(np.abs(stamps_s[lower] - t) <= np.abs(stamps_s[nearest] - t),
                        lower, nearest)
        tolerance = 0.5 * float(np.median(np.diff(stamps_s))) if len(stamps_s) > 1 else 1e-3
        position = np.where(np.abs(stamps_s[pick] - t) <= tolerance, pick, -1)
    out: dict[int, np.ndarray] = {}
    for p, pose in zip(position, poses, strict=True):
        if 0 <= p < len(stamps_s):
            out[int(p)] = pose
    return out
