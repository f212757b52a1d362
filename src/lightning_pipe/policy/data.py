"""Behaviour-cloning tuples from oracle schedules: (I_t under k*_{t-Δ}, k*_{t-Δ}) -> k*_t.

At deployment a command is held for Δ frames, so the image the policy sees at a decision
was taken under the level decided Δ frames earlier. Training tuples reproduce exactly that
at several strides Δ: the decomposition of frame t is relit at the oracle's level of frame
t-Δ and recorded as the camera would (the scorers' capture path: CFA, optional noise, ADC
clipping, demosaic), reduced to the policy's input size, and labelled with the oracle's
level at t.

Oracle schedules hold levels for long stretches, so most strides of a frame lead to the
same previous level and hence the *same* observation. The table therefore holds one row
per distinct observation (sequence, t, k*_{t-Δ}) with the strides that produced it and
their count (``multiplicity``); training weights each row by it, which is exactly the
multi-stride mixture, at a fraction of the rendering and encoder cost. Rows are streamed
frame by frame, so memory stays at one batch of full-size frames whatever the length.

That is the paper's data (``policy.observations: schedule``). It shows each frame only
under the few levels the oracle chose 8-12 frames before it, so once a cloned policy
strays from the oracle at deployment, it sees frames under levels it was never trained on
there (covariate shift), and its errors compound: in the e3f07bb main job ILC, replayed on
the evaluation sequences, chose 0 % at office_loop's stop for 49 of its 59 frames.
``every_level`` shows every frame under every candidate level, each row weighted once and
labelled with the oracle's level at t: the states a straying policy visits, with the
expert's answer there (DAgger's aggregate without its rounds, since CLID renders every
level of every frame), the default. Measured in docs/oracle.md: with the oracle's label
it halved the level error offline but did not help online ("The e3f07bb main job"); with
the regret targets below it won the pre-declared training-sequence check ("ILC trained on
regret").

Given the oracle's energy of each training sequence, every row also carries ``regret``
(K,): what each level would cost the oracle's energy if the policy commanded it at that
decision, held it for one decision interval from the light in force (the row's previous
level), and the oracle took over afterwards (:func:`lightning_pipe.oracle.dp.held_level_regret`).
A label says only which level was best; the regret also says how bad each other level is,
so a loss can charge 0 % in the dark more than 40 % where 50 % was right
(``policy.targets: held_regret``, train.py).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lightning_pipe.capture import (
    capture_rng,
    decomposition_capture_level,
    recording_seed,
    relit_capture,
    sensor_from_metadata,
)
from lightning_pipe.errors import InputError
from lightning_pipe.oracle.dp import cost_to_go, held_level_regret
from lightning_pipe.policy.params import PolicyParams
from lightning_pipe.policy.preprocess import policy_input
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.schedules import Schedule, read_schedule
from lightning_pipe.sensor import SensorModel
from lightning_pipe.store import ArraySpec, TensorTableReader, TensorTableWriter

log = logging.getLogger(__name__)

TUPLES_KIND = "policy_tuples"
TUPLE_SCALARS = {"sequence": "string", "frame_index": "int32", "timestamp_ns": "int64",
                 "previous_level": "float32", "previous_index": "int32",
                 "target_level": "float32", "target_index": "int32",
                 "strides": "string", "multiplicity": "int32"}
_BATCH_COLUMNS = ("image", "previous_level", "target_index", "multiplicity")
REGRET_COLUMN = "regret"


def tuple_plan(level_index: np.ndarray, strides: Sequence[int]) -> np.ndarray:
    """All (t, Δ, previous index k*_{t-Δ}, target index k*_t) with t - Δ >= 0, by t then Δ.

    Returns an (N, 4) int64 array.
    """
    idx = np.asarray(level_index, dtype=np.int64)
    rows = [(t, d, idx[t - d], idx[t]) for t in range(len(idx)) for d in sorted(strides)
            if t - d >= 0]
    return np.asarray(rows, dtype=np.int64).reshape(-1, 4)


def observation_plan(plan: np.ndarray) -> list[tuple[int, int, int, tuple[int, ...]]]:
    """Distinct observations (t, previous index, target index, strides) of a tuple plan,
    ordered by t then previous index."""
    groups: dict[tuple[int, int], list[int]] = {}
    targets: dict[int, int] = {}
    for t, stride, prev, target in np.asarray(plan, dtype=np.int64).reshape(-1, 4):
        groups.setdefault((int(t), int(prev)), []).append(int(stride))
        targets[int(t)] = int(target)
    return [(t, prev, targets[t], tuple(sorted(s))) for (t, prev), s in sorted(groups.items())]


def every_level_plan(level_index: np.ndarray, num_levels: int
                     ) -> list[tuple[int, int, int, tuple[int, ...]]]:
    """Every frame t under every candidate level as the previous one, labelled k*_t.

    Same items as :func:`observation_plan` with no strides: each row stands for itself.
    """
    idx = np.asarray(level_index, dtype=np.int64)
    return [(t, prev, int(idx[t]), ()) for t in range(len(idx)) for prev in range(num_levels)]


#: Relative departure of a recording's median frame spacing from the rate the decision
#: interval was derived for that is still the same rate (clock jitter, a dropped frame),
#: and the largest change of the control period that rounding a hold to whole frames may
#: make.
FRAME_RATE_TOLERANCE = 0.05


def recording_rate_hz(timestamp_ns: np.ndarray) -> float | None:
    """Frame rate from the median spacing of increasing stamps (dropped frames do not
    count); None with fewer than two distinct stamps."""
    spacing = np.diff(np.asarray(timestamp_ns, np.int64))
    spacing = spacing[spacing > 0]
    return None if len(spacing) == 0 else 1e9 / float(np.median(spacing))


def check_frame_rate(path: str | Path, timestamp_ns: np.ndarray, frame_rate_hz: float | None,
                     decision_interval: int) -> None:
    """InputError when ``path``'s frames are not at ``frame_rate_hz`` (None: no check).

    Tuples count strides and hold their regrets in frames of the rate the decision
    interval was derived for (``policy.online.frame_rate_hz / control_hz``). A training
    recording at another rate would teach decisions at another control rate than the one
    deployed, silently.
    """
    rate = None if frame_rate_hz is None else recording_rate_hz(timestamp_ns)
    if frame_rate_hz is None or rate is None:
        return
    if abs(rate / frame_rate_hz - 1.0) > FRAME_RATE_TOLERANCE:
        raise InputError(path, f"frames are at {rate:.4g} Hz, but the policy decides every "
                               f"{decision_interval} frames of {frame_rate_hz:g} Hz data "
                               f"(policy.online.frame_rate_hz), a hold of "
                               f"{decision_interval / frame_rate_hz:g} s that would be "
                               f"{decision_interval / rate:.3g} s here; a training "
                               f"recording must be at {frame_rate_hz:g} Hz")


def hold_for_recording(path: str | Path, timestamp_ns: np.ndarray,
                       frame_rate_hz: float | None, decision_interval: int) -> int:
    """Frames per decision on a recording: the same hold time in seconds as
    ``decision_interval`` frames at ``frame_rate_hz`` (None: ``decision_interval``).

    An offline replay decides at the deployed control rate whatever the recording's rate
    (a 20 Hz bag holds each command for twice the frames of a 10 Hz one). InputError when
    no whole number of frames comes within 5 % of that hold time.
    """
    rate = None if frame_rate_hz is None else recording_rate_hz(timestamp_ns)
    if frame_rate_hz is None or rate is None:
        return decision_interval
    exact = decision_interval * rate / frame_rate_hz
    hold = max(1, int(round(exact)))
    if abs(hold / exact - 1.0) > FRAME_RATE_TOLERANCE:
        raise InputError(path, f"frames are at {rate:.4g} Hz: a hold of "
                               f"{decision_interval / frame_rate_hz:g} s "
                               f"(policy.online.control_hz) is {exact:.3g} frames here, "
                               f"and {hold} would change the control rate by more than "
                               f"{100 * FRAME_RATE_TOLERANCE:g} %")
    return hold


def parse_strides(text: str) -> tuple[int, ...]:
    return tuple(int(s) for s in str(text).split(",") if s)


@dataclass(frozen=True)
class SequenceSource:
    """One sequence's inputs: its CLID decomposition and its oracle schedule."""

    name: str
    decomposition: Path
    schedule: Path


@dataclass
class _Opened:
    source: SequenceSource
    table: DecompositionTable
    schedule: Schedule
    sensor: SensorModel


def open_sequence(source: SequenceSource, params: PolicyParams) -> _Opened:
    """Open and cross-check a decomposition and its schedule (same frames, known levels)."""
    table = DecompositionTable(source.decomposition)
    schedule = read_schedule(source.schedule, params.levels)
    if len(schedule) != len(table):
        raise InputError(source.schedule, f"schedule has {len(schedule)} frames, the "
                                          f"decomposition {source.decomposition} has {len(table)}")
    frames = table.table.column("frame_index").astype(np.int64)
    if not np.array_equal(frames, schedule.frame_index):
        i = int(np.argmax(frames != schedule.frame_index))
        raise InputError(source.schedule, f"row {i}: frame_index {schedule.frame_index[i]} does "
                                          f"not match the decomposition's {frames[i]}")
    return _Opened(source, table, schedule,
                   sensor_from_metadata(table.metadata, str(source.decomposition)))


def as_captured(ambient: np.ndarray, light: np.ndarray, colour: np.ndarray, level: float,
                capture_level: float | None, sensor: SensorModel, seed: int, frame_index: int,
                noise: bool) -> np.ndarray:
    """Frame t relit to ``level`` and recorded by the one capture model
    (:mod:`lightning_pipe.capture`): the very image the score caches and SLAM see for the
    same (seed, frame, level)."""
    rng = capture_rng(seed, frame_index, level) if noise else None
    return relit_capture(ambient, light, colour, level, capture_level, sensor, rng)


@dataclass(frozen=True)
class ChainEnergy:
    """The oracle's energy of one sequence: unary (T, K) and pairwise (T−1, K, K)."""

    unary: np.ndarray
    pairwise: np.ndarray


class DecisionRegret:
    """Regret of every level for the decisions of one sequence (its cost-to-go made once)."""

    def __init__(self, energy: ChainEnergy, params: PolicyParams):
        self.energy = energy
        self.hold = params.decision_interval
        self.delay = params.actuation_delay
        self.to_go = cost_to_go(energy.unary, energy.pairwise)

    def __call__(self, t: int, previous: int) -> np.ndarray:
        """(K,) float32 regret of each command decided on frame t with ``previous`` in force.

        The command reaches the light ``actuation_delay`` frames later; one decided too late
        to take effect before the sequence ends changes nothing (regret 0 everywhere).
        """
        start = t + self.delay
        if start >= len(self.to_go):
            return np.zeros(self.to_go.shape[1], np.float32)
        return held_level_regret(self.energy.unary, self.energy.pairwise, start, previous,
                                 self.hold, to_go=self.to_go).astype(np.float32)


def oracle_energy(schedule_path: str | Path, scores_path: str | Path,
                  decomposition_path: str | Path, levels: Sequence[float]) -> ChainEnergy:
    """The energy an oracle schedule minimised, rebuilt from its score cache.

    The schedule file carries its weights, power model and calibration; the DP is solved
    again and must give the very schedule stored, or the cache is not the oracle's input.
    """
    from lightning_pipe.digest import file_sha256
    from lightning_pipe.oracle.energy import PowerModel, Weights
    from lightning_pipe.oracle.solve import EnergyCalibration, solve_sequence
    from lightning_pipe.scores.cache import load_cache

    schedule = read_schedule(schedule_path, levels)
    stored = schedule.parameters
    missing = [k for k in ("weights", "power", "calibration") if k not in stored]
    if missing:
        raise InputError(schedule_path, f"is not an oracle schedule: its parameters lack "
                                        f"{missing}")
    lv = np.asarray(levels, np.float64)
    cache = load_cache(scores_path, n_frames=len(schedule), levels=lv,
                       input_sha256=file_sha256(decomposition_path))
    solution = solve_sequence(cache.D, cache.M, lv, Weights.from_mapping(stored["weights"]),
                              PowerModel.from_mapping(stored["power"]),
                              EnergyCalibration.from_json(stored["calibration"],
                                                          str(schedule_path)),
                              str(schedule_path))
    if not np.array_equal(solution.indices, schedule.level_index):
        t = int(np.argmax(solution.indices != schedule.level_index))
        raise InputError(scores_path, f"frame {t}: the oracle solved on this cache chooses "
                                      f"level #{solution.indices[t]}, the schedule "
                                      f"{schedule_path} #{schedule.level_index[t]}: not its input")
    return ChainEnergy(solution.unary, solution.pairwise)


def _check_energy(name: str, energy: ChainEnergy, frames: int, num_levels: int) -> None:
    if energy.unary.shape != (frames, num_levels) or \
            energy.pairwise.shape != (max(frames - 1, 0), num_levels, num_levels):
        raise InputError(name, f"oracle energy is {energy.unary.shape} / "
                               f"{energy.pairwise.shape}, not ({frames}, {num_levels}) frames "
                               f"x levels as its decomposition and schedule")
    if not (np.all(np.isfinite(energy.unary)) and np.all(np.isfinite(energy.pairwise))):
        raise InputError(name, "oracle energy holds NaN or infinite values")


def write_tuples(path: str | Path, sources: Sequence[SequenceSource], params: PolicyParams,
                 batch_size: int = 8, energies: Mapping[str, ChainEnergy] | None = None,
                 frame_rate_hz: float | None = None) -> dict[str, int]:
    """Stream every sequence's observations into ``path``.

    With ``energies`` (the oracle's energy by sequence name) each row also holds its
    ``regret`` vector; with ``frame_rate_hz`` every sequence must be at that rate
    (:func:`check_frame_rate`). Returns ``{"tuples": N, "observations": rows}``. All
    inputs are opened and cross-checked before anything is written.
    """
    opened = [open_sequence(s, params) for s in sources]
    for o in opened:
        check_frame_rate(o.source.schedule, o.schedule.timestamp_ns, frame_rate_hz,
                         params.decision_interval)
    names = [o.source.name for o in opened]
    if len(set(names)) != len(names):
        raise InputError(str(path), f"sequence names repeat: {names}")
    regrets: dict[str, DecisionRegret] = {}
    if energies is not None:
        for o in opened:
            if o.source.name not in energies:
                raise InputError(o.source.name, "no oracle energy given for this sequence")
            _check_energy(o.source.name, energies[o.source.name], len(o.table), params.num_levels)
            regrets[o.source.name] = DecisionRegret(energies[o.source.name], params)
    if params.observations == "every_level":  # each row stands for itself
        observations = [every_level_plan(o.schedule.level_index, params.num_levels)
                        for o in opened]
        total = int(sum(len(o) for o in observations))
    else:
        plans = [tuple_plan(o.schedule.level_index, params.strides) for o in opened]
        observations = [observation_plan(p) for p in plans]
        total = int(sum(len(p) for p in plans))
    rows = int(sum(len(o) for o in observations))
    if total == 0:
        raise InputError(str(sources[0].schedule) if sources else str(path),
                         f"no tuples: every sequence is shorter than the smallest stride "
                         f"{min(params.strides)}")
    levels = np.asarray(params.levels, dtype=np.float32)
    h, w = params.input_height, params.input_width
    metadata = {
        "levels": [float(k) for k in levels], "strides": list(params.strides),
        "input_width": w, "input_height": h, "sensor_noise": params.sensor_noise,
        "seed": params.seed, "tuples": total, "observations": rows,
        "observation_levels": params.observations,
        "regret": ({"decision_interval": params.decision_interval,
                    "actuation_delay": params.actuation_delay} if regrets else None),
        "sequences": {o.source.name: {"frames": len(o.table),
                                      "decomposition": str(o.source.decomposition),
                                      "schedule": str(o.source.schedule)} for o in opened},
    }
    arrays = [ArraySpec("image", (h, w, 3))]
    if regrets:
        arrays.append(ArraySpec(REGRET_COLUMN, (params.num_levels,), "float32"))
    with TensorTableWriter(path, TUPLES_KIND, arrays, TUPLE_SCALARS,
                           metadata, rows_per_group=64) as writer, \
            tqdm(total=rows, desc="policy tuples", unit="obs", leave=False) as bar:
        for o, obs in zip(opened, observations, strict=True):
            by_frame: dict[int, list[tuple[int, int, int, tuple[int, ...]]]] = {}
            for item in obs:
                by_frame.setdefault(item[0], []).append(item)
            stamps = o.schedule.timestamp_ns
            capture_level = decomposition_capture_level(o.table.metadata)
            noise_seed = recording_seed(params.seed, o.table.metadata)
            regret = regrets.get(o.source.name)
            t = 0  # row number; open_sequence checked that schedule rows are the same frames
            for frame_rows, ambient, light in o.table.iter_components(batch_size):
                for j in range(len(frame_rows)):
                    for _, prev, target, strides in by_frame.get(t, []):
                        image = as_captured(ambient[j], light[j], o.table.light_colour,
                                            float(levels[prev]), capture_level, o.sensor,
                                            noise_seed, int(frame_rows[j]),
                                            params.sensor_noise)
                        small = policy_input(image, w, h)
                        extra = {} if regret is None else {REGRET_COLUMN: regret(t, prev)}
                        writer.append(sequence=o.source.name, frame_index=int(frame_rows[j]),
                                      timestamp_ns=int(stamps[t]),
                                      previous_level=float(levels[prev]), previous_index=prev,
                                      target_level=float(levels[target]), target_index=target,
                                      strides=",".join(str(s) for s in strides),
                                      # every_level rows have no strides: weight 1
                                      multiplicity=len(strides) or 1, image=small,
                                      **extra)
                        bar.update(1)
                    t += 1
            log.info("%s: %d distinct observations (%s) from %d frames",
                     o.source.name, len(obs), params.observations, len(o.table))
    return {"tuples": total, "observations": rows}


class TupleTable:
    """Read access to a ``policy_tuples`` table, checked against the params in use."""

    def __init__(self, path: str | Path, params: PolicyParams | None = None):
        self.table = TensorTableReader(path, kind=TUPLES_KIND)
        self.path = self.table.path
        self.metadata = self.table.metadata
        spec = self.table.arrays.get("image")
        if spec is None or len(spec.shape) != 3 or spec.shape[2] != 3:
            raise InputError(self.path, "tuples table lacks an (H, W, 3) image column")
        self.height, self.width = spec.shape[0], spec.shape[1]
        if params is not None:
            if (self.width, self.height) != (params.input_width, params.input_height):
                raise InputError(self.path, f"tuples are {self.width}x{self.height}, the config "
                                            f"asks for {params.input_width}x{params.input_height}")
            found = [float(k) for k in self.metadata.get("levels", [])]
            if len(found) != params.num_levels or not np.allclose(found, params.levels,
                                                                  atol=1e-6):
                raise InputError(self.path, f"tuples were made for levels {found}, the config "
                                            f"has {list(params.levels)}")

    def __len__(self) -> int:
        return len(self.table)

    @property
    def has_regret(self) -> bool:
        return REGRET_COLUMN in self.table.arrays

    @property
    def _columns(self) -> list[str]:
        return list(_BATCH_COLUMNS) + ([REGRET_COLUMN] if self.has_regret else [])

    def scalars(self) -> dict[str, np.ndarray]:
        return {name: self.table.column(name) for name in TUPLE_SCALARS}

    def _decode(self, batch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        batch["image"] = batch["image"].astype(np.float32)
        if not np.all(np.isfinite(batch["image"])):
            raise InputError(self.path, "tuple images hold NaN or infinite values")
        regret = batch.get(REGRET_COLUMN)
        if regret is not None and not (np.all(np.isfinite(regret)) and np.all(regret >= 0)):
            raise InputError(self.path, "tuple regrets hold NaN, infinite or negative values")
        return batch

    def iter_batches(self, batch_size: int = 64) -> Iterator[dict[str, np.ndarray]]:
        """Yield dicts: ``image`` (B, H, W, 3) float32, ``previous_level``, ``target_index``,
        ``multiplicity`` (and ``regret`` (B, K) where the table has it), in row order."""
        for batch in self.table.iter_batches(self._columns, batch_size):
            yield self._decode(batch)

    def rows(self, rows: Sequence[int] | np.ndarray) -> dict[str, np.ndarray]:
        return self._decode(self.table.take(rows, self._columns))
