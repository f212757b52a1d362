"""Tiny inputs for the policy tests: a stand-in CLID checkpoint, decompositions, schedules.

The synthetic sequence has a known "oracle": ambient brightness swings over time and the
oracle's level is high when the scene is dark, low when it is bright, so a working policy
can learn it from the relit image and the previous level.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lightning_pipe.clid.checkpoint import save_checkpoint
from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.clid.model import CLIDNet
from lightning_pipe.policy.data import SequenceSource
from lightning_pipe.policy.params import PolicyParams
from lightning_pipe.relight import decomposition_writer
from lightning_pipe.schedules import Schedule, write_schedule
from lightning_pipe.sensor import SensorModel

H, W = 24, 32
LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)
TINY_CLID = ModelConfig(depth=2, base_channels=4, max_channels=16)


def tiny_params(**over) -> PolicyParams:
    base = {"levels": list(LEVELS), "strides": [2, 3], "input_width": 16, "input_height": 12,
            "hidden": [16], "epochs": 20, "batch_size": 16, "decision_interval": 3,
            "learning_rate": 3e-3,
            # The paper's tuples and targets unless a test asks otherwise (no score caches).
            "observations": "schedule", "targets": "oracle_level"}
    base.update(over)
    return PolicyParams.from_json(base)


def tiny_clid_checkpoint(path: Path, seed: int = 0) -> Path:
    import torch

    torch.manual_seed(seed)
    save_checkpoint(path, CLIDNet(TINY_CLID), {"stage": "test"})
    return path


def brightness(t: np.ndarray, period: float = 20.0, phase: float = 0.0) -> np.ndarray:
    return 0.5 + 0.45 * np.sin(2 * np.pi * t / period + phase)


def oracle_indices(b: np.ndarray, num_levels: int = len(LEVELS)) -> np.ndarray:
    return np.clip(np.rint((1.0 - b) * (num_levels - 1)), 0, num_levels - 1).astype(np.int32)


def write_sequence(root: Path, name: str, frames: int = 30, seed: int = 0, phase: float = 0.0,
                   levels=LEVELS, nan_frame: int | None = None,
                   period_ns: int = 100_000_000) -> SequenceSource:
    """A decomposition table and its oracle schedule under ``root`` (10 Hz by default)."""
    rng = np.random.default_rng(seed)
    texture = rng.uniform(0.2, 1.0, size=(H, W, 3)).astype(np.float32)
    t = np.arange(frames)
    b = brightness(t, phase=phase)
    decomposition = root / f"{name}_relit.parquet"
    meta = {"light_colour": [1.0, 0.9, 0.8], "sensor": SensorModel().to_json(),
            "capture_level": 0.5}
    with decomposition_writer(decomposition, H, W, meta) as writer:
        for i in t:
            ambient = 0.6 * b[i] * texture
            if nan_frame is not None and i == nan_frame:
                ambient = ambient.copy()
                ambient[0, 0, 0] = np.nan
            light = 0.5 * texture[..., :1]
            writer.append(frame_index=int(i), timestamp_ns=int(i) * period_ns,
                          ambient=ambient, light=light)
    idx = oracle_indices(b, len(levels))
    schedule = root / f"{name}_oracle.parquet"
    write_schedule(schedule, Schedule("oracle", t, t * period_ns, idx, levels,
                                      parameters={"test": True}))
    return SequenceSource(name, decomposition, schedule)


def write_oracle_with_scores(source: SequenceSource, seed: int = 0) -> tuple[Path, Path]:
    """Replace ``source``'s schedule by the oracle of a random score cache (written beside it).

    The cache's D favours the synthetic oracle's level, so the DP's schedule is a real one;
    the schedule carries its weights, power and calibration as the oracle command writes
    them. Returns (scores, schedule).
    """
    from lightning_pipe.digest import file_sha256
    from lightning_pipe.oracle.energy import PowerModel, Weights
    from lightning_pipe.oracle.solve import EnergyCalibration, TermScale, solve_sequence
    from lightning_pipe.relight import DecompositionTable
    from lightning_pipe.schedules import read_schedule
    from lightning_pipe.scores.cache import SCORES_FORMAT, ScoreChunk, write_scores

    rng = np.random.default_rng(seed)
    base = read_schedule(source.schedule, LEVELS)
    frames, k = len(base), len(LEVELS)
    distance = np.abs(np.arange(k)[None, :] - base.level_index[:, None]) / (k - 1)
    D = np.clip(0.5 * distance + 0.05 * rng.random((frames, k)), 0, 1).astype(np.float32)
    M = rng.uniform(0.2, 0.9, (frames - 1, k, k)).astype(np.float32)
    table = DecompositionTable(source.decomposition)
    scores = source.schedule.with_name(source.name + "_scores.npz")
    write_scores(scores, ScoreChunk(D, M, np.asarray(LEVELS, np.float32), 0, frames,
                                    {"format": SCORES_FORMAT,
                                     "input": {"frames": frames,
                                               "sha256": file_sha256(table.path)}}))
    weights = Weights(lambda_D=1.0, lambda_P=0.2, lambda_M=0.3, lambda_S=0.3)
    calibration = EnergyCalibration(TermScale(0.0, 1.0), TermScale(0.0, 1.0), (5.0, 95.0), ("a",))
    solution = solve_sequence(D, M, np.asarray(LEVELS), weights, PowerModel(), calibration)
    write_schedule(source.schedule, Schedule(
        "oracle", base.frame_index, base.timestamp_ns, solution.indices, LEVELS,
        parameters={"weights": weights.to_json(), "power": PowerModel().to_json(),
                    "calibration": calibration.to_json()}))
    return scores, source.schedule
