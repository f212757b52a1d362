"""Training data for CLID: MIT pairs and static scenes as stacks of images at known levels.

Both sources become :class:`SceneSet`: per scene an image stack (L, H, W, 3) at levels (L,)
— for MIT the two endpoints (ambient = dir 0 at k=0, co-located = dir 2 at k=1, every other
level synthesised by linear mixing); for static scenes the captures at 0/25/50/75/100 %.
Training sets are held in memory as float16 (N·L·H·W·3·2 bytes); sequences are never loaded
here (inference streams them).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lightning_pipe.capture import capture_linear
from lightning_pipe.errors import InputError, refuse_non_finite
from lightning_pipe.sensor import SensorModel
from lightning_pipe.store import TensorTableReader

MIT_KIND = "mit_pairs"
STATIC_KIND = "static"


@dataclass
class SceneSet:
    """Image stacks per scene; ``mixing`` scenes have exactly the levels (0, 1)."""

    names: list[str]
    levels: list[np.ndarray]   # per scene (L,) float32, sorted
    images: list[np.ndarray]   # per scene (L, H, W, 3) float16
    mixing: bool = False
    ambient_gt: dict[str, np.ndarray] = field(default_factory=dict)  # scene -> (H, W, 3)
    light_gt: dict[str, np.ndarray] = field(default_factory=dict)    # scene -> (H, W, 3)
    sensor: SensorModel = field(default_factory=SensorModel)

    def subset(self, names: Sequence[str]) -> SceneSet:
        index = {n: i for i, n in enumerate(self.names)}
        keep = [index[n] for n in names]
        return SceneSet([self.names[i] for i in keep], [self.levels[i] for i in keep],
                        [self.images[i] for i in keep], self.mixing,
                        {n: self.ambient_gt[n] for n in names if n in self.ambient_gt},
                        {n: self.light_gt[n] for n in names if n in self.light_gt}, self.sensor)

    def capture(self, scene: str, level: float) -> np.ndarray:
        """The scene's image at ``level`` as float32 (must be a captured level)."""
        i = self.names.index(scene)
        match = np.flatnonzero(np.isclose(self.levels[i], level, atol=1e-4))
        if len(match) == 0:
            raise KeyError(f"scene {scene} has no capture at level {level}")
        return self.images[i][match[0]].astype(np.float32)


def _image_shape(reader: TensorTableReader, name: str) -> tuple[int, int]:
    spec = reader.arrays.get(name)
    if spec is None:
        raise InputError(reader.path, f"has no array column '{name}'")
    meta_hw = (reader.metadata.get("height"), reader.metadata.get("width"))
    if len(spec.shape) != 3 or spec.shape[2] != 3:
        raise InputError(reader.path, f"array {name} has shape {spec.shape}, expected (H, W, 3)")
    if meta_hw != (None, None) and tuple(spec.shape[:2]) != meta_hw:
        raise InputError(reader.path, f"array {name} is {spec.shape[:2]} but metadata says "
                                      f"height, width = {meta_hw}")
    return int(spec.shape[0]), int(spec.shape[1])


def _sensor(reader: TensorTableReader) -> SensorModel:
    raw = reader.metadata.get("sensor")
    if not raw:
        return SensorModel()
    try:
        return SensorModel.from_json(raw)
    except (TypeError, ValueError) as exc:
        raise InputError(reader.path, f"unusable sensor metadata ({exc})") from exc


def load_mit_pairs(path: str | Path) -> SceneSet:
    """Read a ``mit_pairs`` table: one (ambient, flash) pair per scene."""
    reader = TensorTableReader(path, kind=MIT_KIND)
    for name in ("ambient", "flash"):
        _image_shape(reader, name)
    names, stacks = [], []
    for batch in reader.iter_batches(["scene", "ambient", "flash"], batch_size=8):
        for scene, amb, flash in zip(batch["scene"], batch["ambient"], batch["flash"], strict=True):
            refuse_non_finite(reader.path, [scene], "scene", ambient=amb[None], flash=flash[None])
            names.append(str(scene))
            stacks.append(np.stack([amb, flash]).astype(np.float16))
    if not names:
        raise InputError(reader.path, "holds no scenes")
    if len(set(names)) != len(names):
        raise InputError(reader.path, "scene names are not unique")
    levels = [np.array([0.0, 1.0], dtype=np.float32) for _ in names]
    return SceneSet(names, levels, stacks, mixing=True)


def load_static(path: str | Path) -> SceneSet:
    """Read a ``static`` table: captures per (scene, level), optional ground-truth rows."""
    reader = TensorTableReader(path, kind=STATIC_KIND)
    _image_shape(reader, "image")
    captures: dict[str, dict[float, np.ndarray]] = defaultdict(dict)
    ambient_gt: dict[str, np.ndarray] = {}
    light_gt: dict[str, np.ndarray] = {}
    for batch in reader.iter_batches(["scene", "role", "level", "image"], batch_size=8):
        for scene, role, level, image in zip(batch["scene"], batch["role"], batch["level"],
                                             batch["image"], strict=True):
            scene, role = str(scene), str(role)
            row = f"{scene} ({role}, level {level})"
            what = f"scene {row}"
            refuse_non_finite(reader.path, [row], "scene", image=image[None])
            if role == "capture":
                if not (np.isfinite(level) and 0.0 <= level <= 1.0):
                    raise InputError(reader.path, f"{what}: capture level must be in [0, 1]")
                key = round(float(level), 4)
                if key in captures[scene]:
                    raise InputError(reader.path, f"{what}: two captures at the same level")
                captures[scene][key] = image.astype(np.float16)
            elif role == "ambient_gt":
                ambient_gt[scene] = image.astype(np.float32)
            elif role == "light_gt":
                light_gt[scene] = image.astype(np.float32)
            else:
                raise InputError(reader.path, f"{what}: unknown role '{role}'")
    if not captures:
        raise InputError(reader.path, "holds no captures")
    names, levels, stacks = [], [], []
    for scene in sorted(captures):
        by_level = captures[scene]
        if 0.0 not in by_level:
            raise InputError(reader.path, f"scene {scene} has no capture at level 0 "
                                          "(needed to supervise the ambient component)")
        if len(by_level) < 2:
            raise InputError(reader.path, f"scene {scene} needs a capture at a level > 0")
        order = sorted(by_level)
        names.append(scene)
        levels.append(np.array(order, dtype=np.float32))
        stacks.append(np.stack([by_level[k] for k in order]))
    return SceneSet(names, levels, stacks, mixing=False, ambient_gt=ambient_gt,
                    light_gt=light_gt, sensor=_sensor(reader))


def split_scenes(names: Sequence[str], fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """(train, held-out) scene names: round(f·n) held out, drawn by a seeded permutation.

    Only scenes that nothing else in the set repeats may be held out: a simulated still of a
    scenario building shares that building's geometry and materials with every other still
    of it (and with the MIT-layout pre-training pairs from the same buildings), so those
    always train (:func:`lightning_pipe.stills.repeats_a_building`); procedural stills and
    stills not named by the simulator are each a scene of their own. Depends only on the set
    of names, the fraction and the seed, so training and evaluation (and a later rerun) agree
    without sharing state. At least one scene lands on each side.
    """
    from lightning_pipe.stills import repeats_a_building

    ordered = sorted(set(names))
    if len(ordered) < 2:
        raise ValueError("need at least two scenes to hold some out")
    candidates = [n for n in ordered if not repeats_a_building(n)]
    if not candidates:
        raise ValueError("every scene is a view of a building other scenes show: none can be "
                         "held out as unseen (static.building_fraction < 1 gives procedural "
                         "stills)")
    n_held = min(max(1, math.floor(fraction * len(ordered) + 0.5)), len(ordered) - 1,
                 len(candidates))
    perm = np.random.default_rng(seed).permutation(len(candidates))
    held = sorted(candidates[i] for i in perm[:n_held])
    train = [n for n in ordered if n not in set(held)]
    return train, held


@dataclass
class Batch:
    """One training batch (numpy, NCHW). Two inputs per sample at different levels."""

    inputs: np.ndarray         # (B, 2, 3, h, w)
    input_levels: np.ndarray   # (B, 2)
    targets: np.ndarray        # (B, T, 3, h, w)
    target_levels: np.ndarray  # (B, T)
    ambient: np.ndarray        # (B, 3, h, w): the scene at k = 0


class BatchSampler:
    """Seeded random crops, flips, level choices and ambient/light gains from a SceneSet.

    The gains (log-uniform in ``ambient_gain`` and ``light_gain``) rescale the ambient part
    and the onboard light's part of a scene independently — the image model is linear, so
    this makes new, physically valid scenes with other ambient-to-light ratios. That ratio
    is exactly what CLID must infer, and with few scenes the network would otherwise learn
    each scene's ratio by heart. For static captures the light part is ``I_k − I_0``;
    pixels the sensor saturated stay saturated.
    """

    def __init__(self, scenes: SceneSet, crop: Sequence[int], batch_size: int, seed: int,
                 targets: int = 4, sensor_noise: bool = False,
                 ambient_gain: Sequence[float] = (1.0, 1.0),
                 light_gain: Sequence[float] = (1.0, 1.0)):
        self.scenes = scenes
        self.crop = (int(crop[0]), int(crop[1]))
        self.batch_size = batch_size
        self.rng = np.random.default_rng(seed)
        self.targets = targets
        self.sensor_noise = sensor_noise
        self.ambient_gain = (float(ambient_gain[0]), float(ambient_gain[1]))
        self.light_gain = (float(light_gain[0]), float(light_gain[1]))
        if not scenes.names:
            raise ValueError("no training scenes")
        h, w = scenes.images[0].shape[1:3]
        if h < self.crop[0] or w < self.crop[1]:
            # A crop larger than the images: use the whole image instead.
            self.crop = (min(h, self.crop[0]), min(w, self.crop[1]))
        if not scenes.mixing:
            nonzero = [int(np.sum(lv > 0)) for lv in scenes.levels]
            if min(nonzero) < 1:
                raise ValueError("every static scene needs a capture at a level > 0")
            counts = {len(lv) for lv in scenes.levels}
            if len(counts) != 1:
                raise ValueError("static scenes must all be captured at the same number of levels")

    def _gain(self, bounds: tuple[float, float]) -> float:
        lo, hi = bounds
        return float(np.exp(self.rng.uniform(np.log(lo), np.log(hi)))) if hi > lo else lo

    def _crop_flip(self, stack: np.ndarray) -> np.ndarray:
        h, w = stack.shape[1:3]
        ch, cw = self.crop
        y = int(self.rng.integers(0, h - ch + 1))
        x = int(self.rng.integers(0, w - cw + 1))
        out = stack[:, y:y + ch, x:x + cw].astype(np.float32)
        if self.rng.random() < 0.5:
            out = out[:, :, ::-1]
        if self.rng.random() < 0.5:
            out = out[:, ::-1]
        return out

    @staticmethod
    def _mixed(ambient: np.ndarray, light: np.ndarray, levels: np.ndarray) -> np.ndarray:
        k = levels.reshape(-1, 1, 1, 1)
        return np.clip(ambient[None] + k * light[None], 0.0, 1.0)

    def _regained(self, stack: np.ndarray, levels: np.ndarray, g_amb: float, g_light: float
                  ) -> np.ndarray:
        """Static captures with their ambient and light parts rescaled (see class doc)."""
        if g_amb == 1.0 and g_light == 1.0:
            return stack
        zero = stack[int(np.flatnonzero(levels == 0)[0])]
        out = np.clip(g_amb * zero[None] + g_light * (stack - zero[None]), 0.0, 1.0)
        return np.where(stack >= 0.999, 1.0, out)

    def sample(self) -> Batch:
        inputs, in_levels, targets, t_levels, ambients = [], [], [], [], []
        for _ in range(self.batch_size):
            i = int(self.rng.integers(len(self.scenes.names)))
            stack = self._crop_flip(self.scenes.images[i])
            g_amb, g_light = self._gain(self.ambient_gain), self._gain(self.light_gain)
            if self.scenes.mixing:
                ambient = g_amb * stack[0]
                light = g_light * (stack[1] - stack[0])
                k_in = self.rng.uniform(0.1, 1.0, size=2).astype(np.float32)
                k_t = np.concatenate([[0.0, 1.0], self.rng.uniform(0.0, 1.0, self.targets - 2)])
                k_t = k_t.astype(np.float32)
                x = self._mixed(ambient, light, k_in)
                if self.sensor_noise:  # the one capture model: CFA noise, then demosaic
                    x = np.stack([capture_linear(xi, self.scenes.sensor, self.rng) for xi in x])
                y = self._mixed(ambient, light, k_t)
                amb = np.clip(ambient, 0.0, 1.0)
            else:
                levels = self.scenes.levels[i]
                stack = self._regained(stack, levels, g_amb, g_light)
                nonzero = np.flatnonzero(levels > 0)
                pick = self.rng.choice(nonzero, size=2, replace=len(nonzero) < 2)
                k_in, x = levels[pick], stack[pick]
                k_t, y = levels, stack
                amb = stack[int(np.flatnonzero(levels == 0)[0])]
            inputs.append(x)
            in_levels.append(k_in)
            targets.append(y)
            t_levels.append(k_t)
            ambients.append(amb)
        return Batch(
            inputs=np.ascontiguousarray(np.stack(inputs).transpose(0, 1, 4, 2, 3), dtype=np.float32),
            input_levels=np.stack(in_levels).astype(np.float32),
            targets=np.ascontiguousarray(np.stack(targets).transpose(0, 1, 4, 2, 3), dtype=np.float32),
            target_levels=np.stack(t_levels).astype(np.float32),
            ambient=np.ascontiguousarray(np.stack(ambients).transpose(0, 3, 1, 2), dtype=np.float32),
        )
