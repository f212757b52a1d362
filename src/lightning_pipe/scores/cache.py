"""The per-sequence score cache: D (T, K), M (T−1, K, K), computed in chunks of frames.

Chunk i of n covers frames ``[start, stop)`` such that the frame *pairs* (t, t+1) are split
into n contiguous runs: neighbouring chunks share their boundary frame, so every pair is
computed exactly once and several processes (or cluster jobs) share a sequence. Every
recording is seeded by its position in the sequence (:mod:`.capture`), so a chunked cache is
bit-identical to an unchunked one; :func:`merge_chunks` checks coverage, shapes, settings,
and that neighbours agree on their shared frame. Memory is bounded by a batch of frames
plus one frame's encodings. File layout: ``docs/formats.md`` ("Scores").
"""

from __future__ import annotations

import json
import logging
import sys
import time
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe import __version__
from lightning_pipe.atomic import atomic_path
from lightning_pipe.capture import decomposition_capture_level, recording_seed
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.relight import DecompositionTable, relight
from lightning_pipe.scores.capture import frame_captures
from lightning_pipe.scores.matching import Matcher
from lightning_pipe.scores.utility import UtilityScorer
from lightning_pipe.sensor import SensorModel

log = logging.getLogger(__name__)

SCORES_FORMAT = "lightning_pipe.scores/1"
# The capture model the candidates were recorded with (lightning_pipe.capture).
CAPTURE_MODEL = "carried-noise/1"
# Meta keys that describe *what* was computed; chunks of one cache must agree on them.
IDENTITY_KEYS = ("format", "scorer", "matcher", "seed", "sensor", "levels", "input",
                 "capture")


@dataclass
class ScoreChunk:
    """Scores of frames ``start .. stop-1`` (a whole cache when start = 0, stop = T)."""

    D: np.ndarray
    M: np.ndarray
    levels: np.ndarray
    start: int
    stop: int
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.meta.get("input", {}).get("frames", self.stop))


def chunk_bounds(n_frames: int, index: int, count: int) -> tuple[int, int]:
    """Frames ``[start, stop)`` of chunk ``index`` of ``count``: pairs split evenly, edges shared."""
    if n_frames < 1:
        raise InputError("decomposition", "has no frames")
    if count < 1:
        raise ConfigError("chunks", f"must be >= 1, got {count}")
    if not 0 <= index < count:
        raise ConfigError("chunk", f"must be in 0..{count - 1}, got {index}")
    pairs = n_frames - 1
    if pairs == 0:
        if count != 1:
            raise ConfigError("chunks", "a one-frame sequence has no pairs to split: use 1 chunk")
        return 0, 1
    if count > pairs:
        raise ConfigError("chunks", f"{count} chunks for {pairs} frame pairs: at most {pairs}")
    lo, hi = index * pairs // count, (index + 1) * pairs // count
    return lo, hi + 1


def compute_chunk(table: DecompositionTable, levels: np.ndarray, scorer: UtilityScorer,
                  matcher: Matcher, sensor: SensorModel, seed: int, start: int, stop: int,
                  batch_frames: int = 4, progress: bool = True) -> ScoreChunk:
    """D and M of frames ``[start, stop)``; each candidate image is encoded exactly once."""
    from tqdm import tqdm

    levels = np.asarray(levels, np.float32)
    seed = recording_seed(seed, table.metadata)  # this sequence's own noise
    k = len(levels)
    n = stop - start
    utility_penalty = np.empty((n, k), np.float32)
    matching = np.empty((max(n - 1, 0), k, k), np.float32)
    extractions_before = getattr(matcher, "extractions", None)
    started = time.perf_counter()
    previous = None
    row = 0
    with tqdm(total=n, desc=f"scores {table.path.stem} [{start},{stop})", unit="frame",
              file=sys.stderr, disable=not progress) as bar:
        capture_level = decomposition_capture_level(table.metadata)
        if capture_level is not None and getattr(scorer, "needs_independent_draws", False):
            # Relit from a noisy capture, a level at or above it carries more noise than a
            # capture there and gets none added: its two draws are one image, and below it
            # they share most of their noise, so the resample measured nothing and D fell
            # at the capture level.
            raise InputError(table.path, f"the {scorer.name} scorer compares independent "
                                         f"recordings of each level, but this decomposition "
                                         f"carries its {capture_level:g} capture's noise; "
                                         "set clid.denoise.enabled (or another scores.scorer)")
        for frame_index, ambient, light in table.iter_components(batch_frames, start, stop):
            images = relight(ambient, light, table.light_colour, levels, clip=False)
            for b in range(len(frame_index)):
                source = None if capture_level is None else relight(
                    ambient[b], light[b], table.light_colour, capture_level, clip=False)
                captures = frame_captures(images[b], sensor, seed, int(frame_index[b]), levels,
                                          source)
                utility = np.asarray(scorer.utility(captures), np.float64)
                _check_scores(utility, (k,), f"scorer {scorer.name}", int(frame_index[b]))
                utility_penalty[row] = 1.0 - np.clip(utility, 0.0, 1.0)
                encoded = matcher.encode(captures)
                if previous is not None:
                    pair = np.asarray(matcher.score(previous, encoded), np.float64)
                    _check_scores(pair, (k, k), f"matcher {matcher.name}", int(frame_index[b]))
                    matching[row - 1] = np.clip(pair, 0.0, 1.0)  # read_scores allows no slack
                previous = encoded
                row += 1
                bar.update()
    if row != n:
        raise InputError(table.path, f"expected frames {start}..{stop - 1}, read {row}")
    wall = time.perf_counter() - started
    extractions = (getattr(matcher, "extractions", 0) - extractions_before
                   if extractions_before is not None else n * k)
    stats = {"wall_s": round(wall, 3), "frames": n, "pairs": max(n - 1, 0) * k * k,
             "extractions": int(extractions), "naive_extractions": 2 * max(n - 1, 0) * k * k}
    log.info("scores [%d, %d): %d frames, %d pairs, %d encodings in %.1f s", start, stop, n,
             stats["pairs"], extractions, wall)
    return ScoreChunk(utility_penalty, matching, levels, start, stop, {"stats": stats})


def _check_scores(values: np.ndarray, shape: tuple[int, ...], who: str, frame: int) -> None:
    """A plugged-in scorer's values may miss [0, 1] by rounding (1e-6), no more; the caller
    clips them, since the cache's reader allows no slack."""
    if values.shape != shape:
        raise ValueError(f"{who} returned shape {values.shape} at frame {frame}, expected {shape}")
    if not np.all(np.isfinite(values)) or values.min() < -1e-6 or values.max() > 1 + 1e-6:
        raise ValueError(f"{who} returned scores outside [0, 1] (or NaN) at frame {frame}")


def chunk_metadata(table: DecompositionTable, levels: np.ndarray, scorer: UtilityScorer,
                   matcher: Matcher, sensor: SensorModel, seed: int, index: int, count: int,
                   start: int, stop: int, input_sha256: str) -> dict[str, Any]:
    return {
        "format": SCORES_FORMAT,
        "package_version": __version__,
        "scorer": scorer.params(),
        "matcher": matcher.params(),
        "seed": int(seed),
        "sensor": sensor.to_json(),
        "capture": {"model": CAPTURE_MODEL,
                    "capture_level": decomposition_capture_level(table.metadata)},
        "levels": [float(v) for v in levels],
        "input": {"path": str(table.path), "sha256": input_sha256, "frames": len(table),
                  "height": table.height, "width": table.width},
        "chunk": {"index": index, "count": count, "start": start, "stop": stop},
    }


def write_scores(path: str | Path, chunk: ScoreChunk) -> Path:
    """Write a chunk (or a whole cache) as .npz, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, D=chunk.D.astype(np.float32), M=chunk.M.astype(np.float32),
                 levels=np.asarray(chunk.levels, np.float32), start=np.int64(chunk.start),
                 stop=np.int64(chunk.stop), meta=np.array(json.dumps(chunk.meta, sort_keys=True)))
    return path


def read_scores(path: str | Path) -> ScoreChunk:
    """Read and check a chunk or cache: keys, shapes, dtypes, no NaN, values in [0, 1]."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ("D", "M", "levels", "start", "stop", "meta") if k not in data]
            if missing:
                raise InputError(path, f"not a score cache: lacks {missing}")
            arrays = {k: data[k] for k in ("D", "M", "levels", "start", "stop", "meta")}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise InputError(path, f"not a readable .npz file ({exc})") from exc
    try:
        meta = json.loads(str(arrays["meta"]))
    except json.JSONDecodeError as exc:
        raise InputError(path, f"corrupt meta JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise InputError(path, "corrupt meta JSON (not an object)")
    if meta.get("format") != SCORES_FORMAT:
        raise InputError(path, f"meta format is {meta.get('format')!r}, expected {SCORES_FORMAT}")
    d, m, levels = arrays["D"], arrays["M"], arrays["levels"]
    try:
        start, stop = int(arrays["start"]), int(arrays["stop"])
    except (TypeError, ValueError) as exc:
        raise InputError(path, f"start and stop must be frame numbers ({exc})") from exc
    n, k = stop - start, levels.shape[0] if levels.ndim == 1 else -1
    if levels.ndim != 1 or k < 1:
        raise InputError(path, f"levels has shape {levels.shape}, expected (K,)")
    if (not np.issubdtype(levels.dtype, np.number) or not np.all(np.isfinite(levels))
            or np.any(levels < 0) or np.any(levels > 1) or np.any(np.diff(levels) <= 0)):
        raise InputError(path, f"levels {levels.tolist()} are not increasing light levels in "
                               "[0, 1]")
    if d.shape != (n, k):
        raise InputError(path, f"D has shape {d.shape}, expected {(n, k)} for frames "
                               f"[{start}, {stop}) and {k} levels")
    if m.shape != (max(n - 1, 0), k, k):
        raise InputError(path, f"M has shape {m.shape}, expected {(max(n - 1, 0), k, k)}")
    for name, values in (("D", d), ("M", m)):
        bad = ~np.isfinite(values)
        if bad.any():
            where = np.argwhere(bad)[0].tolist()
            raise InputError(path, f"{name} holds {int(bad.sum())} non-finite values "
                                   f"(first at index {where})")
        if values.size and (values.min() < 0 or values.max() > 1):
            raise InputError(path, f"{name} has values outside [0, 1] "
                                   f"(min {values.min():.3g}, max {values.max():.3g})")
    return ScoreChunk(d.astype(np.float32), m.astype(np.float32), levels.astype(np.float32),
                      start, stop, meta)


def merge_chunks(chunks: Sequence[ScoreChunk], paths: Sequence[str | Path]) -> ScoreChunk:
    """One cache from all chunks of a sequence; refuses gaps, overlaps, mixed settings."""
    if not chunks:
        raise ConfigError("inputs", "no chunks to merge")
    identity: dict[str, Any] = {k: chunks[0].meta.get(k) for k in IDENTITY_KEYS}
    for chunk, path in zip(chunks, paths, strict=True):
        for key in IDENTITY_KEYS:
            if chunk.meta.get(key) != identity[key]:
                raise InputError(path, f"meta '{key}' differs from {paths[0]}: chunks of "
                                       "different inputs or settings")
    count = len(chunks)
    order = sorted(range(count), key=lambda i: chunks[i].meta.get("chunk", {}).get("index", -1))
    n_frames = int(identity["input"]["frames"]) if identity.get("input") else chunks[0].stop
    for position, i in enumerate(order):
        info = chunks[i].meta.get("chunk", {})
        if info.get("count") != count or info.get("index") != position:
            raise InputError(paths[i], f"is chunk {info.get('index')} of {info.get('count')}; "
                                       f"merging {count} chunks needs indices 0..{count - 1} once each")
        expected = chunk_bounds(n_frames, position, count)
        if (chunks[i].start, chunks[i].stop) != expected:
            raise InputError(paths[i], f"covers frames [{chunks[i].start}, {chunks[i].stop}), "
                                       f"chunk {position} of {count} must cover {list(expected)}")
    d_parts: list[np.ndarray] = []
    m_parts: list[np.ndarray] = []
    for position, i in enumerate(order):
        c = chunks[i]
        if position > 0 and not np.allclose(d_parts[-1][-1], c.D[0], atol=1e-6):
            raise InputError(paths[i], f"disagrees with the previous chunk on shared frame "
                                       f"{c.start}: computed with different code or inputs")
        d_parts.append(c.D if position == 0 else c.D[1:])
        m_parts.append(c.M)
    stats = [c.meta.get("stats", {}) for c in chunks]
    meta = dict(identity, package_version=chunks[0].meta.get("package_version"),
                chunk={"index": 0, "count": 1, "start": 0, "stop": n_frames, "merged_from": count},
                stats={key: round(sum(s.get(key, 0) for s in stats), 3)
                       for key in ("wall_s", "pairs", "extractions", "naive_extractions")})
    merged = ScoreChunk(np.concatenate(d_parts), np.concatenate(m_parts), chunks[0].levels,
                        0, n_frames, meta)
    if merged.D.shape[0] != n_frames:
        raise InputError(paths[0], f"merged D has {merged.D.shape[0]} frames, expected {n_frames}")
    return merged


def load_cache(path: str | Path, n_frames: int | None = None,
               levels: np.ndarray | None = None, input_sha256: str | None = None) -> ScoreChunk:
    """A complete cache, checked against the sequence it is to be used with."""
    cache = read_scores(path)
    if cache.start != 0 or cache.stop != cache.n_frames:
        raise InputError(path, f"covers frames [{cache.start}, {cache.stop}) of "
                               f"{cache.n_frames}: a chunk, not a merged cache")
    if n_frames is not None and cache.D.shape[0] != n_frames:
        raise InputError(path, f"holds {cache.D.shape[0]} frames, the sequence has {n_frames}")
    if levels is not None and (len(levels) != len(cache.levels)
                               or not np.allclose(levels, cache.levels, atol=1e-6)):
        raise InputError(path, f"levels {cache.levels.tolist()} differ from the requested "
                               f"{np.asarray(levels).tolist()}")
    if input_sha256 is not None:
        have = cache.meta.get("input", {}).get("sha256")
        if have != input_sha256:
            raise InputError(path, "was computed from a different decomposition "
                                   f"(sha256 {str(have)[:12]}…, input is {input_sha256[:12]}…)")
    return cache
