"""MIT Multi-Illumination layout -> ``results/ingest/mit.parquet`` (kind ``mit_pairs``).

Reads ``<root>/<scene>/dir_0_mip<m>.exr`` (treated as ambient) and ``dir_2_mip<m>.exr``
(the co-located light) — the real dataset's layout, so the same code runs on the real data.
Each pair is centre-cropped to the training aspect ratio, area-resized to the training size
and scaled by one factor so that the flash image's 99.9th percentile is 0.9 (the same
factor for both keeps their physical ratio).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.atomic import refuse_overwriting_inputs
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.formats.exr import read_exr
from lightning_pipe.params import defaults, filled, get_bool, get_choice, get_number
from lightning_pipe.store import ArraySpec, TensorTableWriter

log = logging.getLogger(__name__)

MIT_KIND = "mit_pairs"
MIT_PARAMS = {"mip", "height", "width", "max_scenes", "split", "clip"}
AMBIENT_DIR, FLASH_DIR = 0, 2
PERCENTILE, TARGET = 99.9, 0.9
TEST_PREFIX = "everett"  # the dataset's test split
# mip, height, width and max_scenes are the config's ``mit`` block (max_scenes is its
# ``scenes``): their defaults are the schema's. split and clip are no config keys (the
# workflow never passes them): knobs of a command run by hand, defaulted here.
_MIT = defaults("mit")
_MIT_SOURCES = {"max_scenes": "mit.scenes"}
COMMAND_DEFAULTS: dict[str, Any] = {"split": "all", "clip": True}


@dataclass(frozen=True)
class MitParams:
    mip: int = _MIT["mip"]
    height: int = _MIT["height"]
    width: int = _MIT["width"]
    max_scenes: int | None = _MIT["scenes"]  # None: every scene
    split: str = COMMAND_DEFAULTS["split"]  # "train" drops, "test" keeps only, scenes everett*
    clip: bool = COMMAND_DEFAULTS["clip"]   # clip to [0, 1] like every linear image here

    @classmethod
    def from_json(cls, params: Mapping[str, Any]) -> MitParams:
        unknown = sorted(set(params) - MIT_PARAMS)
        if unknown:
            raise ConfigError(unknown[0], f"unknown parameter; known: {sorted(MIT_PARAMS)}")
        # a given null max_scenes stays null (every scene): only absent keys are filled
        params = {**COMMAND_DEFAULTS, **filled("mit", params, extra=_MIT_SOURCES)}
        return cls(
            mip=get_number(params, "mip", minimum=0, maximum=5, integer=True),
            height=get_number(params, "height", minimum=2, integer=True),
            width=get_number(params, "width", minimum=2, integer=True),
            max_scenes=get_number(params, "max_scenes", minimum=1, integer=True, optional=True),
            split=get_choice(params, "split", ("all", "train", "test")),
            clip=get_bool(params, "clip"),
        )


def pair_paths(scene_dir: Path, mip: int) -> tuple[Path, Path]:
    return (scene_dir / f"dir_{AMBIENT_DIR}_mip{mip}.exr",
            scene_dir / f"dir_{FLASH_DIR}_mip{mip}.exr")


def find_scenes(root: Path, params: MitParams) -> tuple[list[str], list[str]]:
    """(usable scenes, skipped scenes lacking a file) in name order, after split/max_scenes."""
    if not root.is_dir():
        raise InputError(root, "MIT dataset root is not a directory")
    scenes, skipped = [], []
    for scene_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        name = scene_dir.name
        is_test = name.startswith(TEST_PREFIX)
        if (params.split == "train" and is_test) or (params.split == "test" and not is_test):
            continue
        if all(p.is_file() for p in pair_paths(scene_dir, params.mip)):
            scenes.append(name)
        else:
            skipped.append(name)
    if skipped:
        log.warning("%s: skipped %d scene folders without dir_%d/dir_%d at mip %d: %s",
                    root, len(skipped), AMBIENT_DIR, FLASH_DIR, params.mip, skipped[:5])
    if params.max_scenes is not None:
        scenes = scenes[:params.max_scenes]
    if not scenes:
        raise InputError(root, f"no scene folder holds dir_{AMBIENT_DIR}_mip{params.mip}.exr and "
                               f"dir_{FLASH_DIR}_mip{params.mip}.exr (split '{params.split}')")
    return scenes, skipped


def crop_resize(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Centre-crop to the target aspect ratio, then area-resize (no distortion, no aliasing)."""
    import cv2

    h, w = image.shape[:2]
    if h * width > w * height:          # too tall: crop rows
        new_h = max(1, round(w * height / width))
        top = (h - new_h) // 2
        image = image[top:top + new_h]
    elif h * width < w * height:        # too wide: crop columns
        new_w = max(1, round(h * width / height))
        left = (w - new_w) // 2
        image = image[:, left:left + new_w]
    interpolation = cv2.INTER_AREA if image.shape[0] >= height else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(image), (width, height), interpolation=interpolation)


def normalise_pair(ambient: np.ndarray, flash: np.ndarray, clip: bool
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """Scale both so the flash image's 99.9th percentile is 0.9; returns the factor too."""
    reference = float(np.percentile(flash, PERCENTILE))
    if not reference > 0:
        raise ValueError(f"flash image is black (99.9th percentile {reference})")
    scale = TARGET / reference
    ambient, flash = ambient * np.float32(scale), flash * np.float32(scale)
    if clip:
        ambient, flash = np.clip(ambient, 0.0, 1.0), np.clip(flash, 0.0, 1.0)
    return ambient.astype(np.float32), flash.astype(np.float32), scale


def ingest_mit(root: str | Path, out_path: str | Path, params: MitParams) -> int:
    """Write the MIT pairs table; returns the number of scenes."""
    from tqdm import tqdm

    root = Path(root)
    scenes, skipped = find_scenes(root, params)
    # --out inside the dataset must not replace one of its EXR files
    refuse_overwriting_inputs([p for scene in scenes for p in pair_paths(root / scene, params.mip)],
                              [out_path])
    shape = (params.height, params.width, 3)
    metadata = {"height": params.height, "width": params.width, "mip": params.mip,
                "root": str(root), "scenes": scenes, "scenes_skipped": skipped,
                "split": params.split, "percentile": PERCENTILE, "percentile_target": TARGET,
                "clipped": params.clip, "ambient_dir": AMBIENT_DIR, "flash_dir": FLASH_DIR}
    with TensorTableWriter(out_path, MIT_KIND,
                           [ArraySpec("ambient", shape, "float32"),
                            ArraySpec("flash", shape, "float32")],
                           {"scene": "string", "scale": "float64"}, metadata,
                           rows_per_group=8) as writer:
        for scene in tqdm(scenes, desc="mit", unit="scene", leave=False):
            ambient_path, flash_path = pair_paths(root / scene, params.mip)
            ambient, flash = read_exr(ambient_path), read_exr(flash_path)
            if ambient.shape != flash.shape:
                raise InputError(flash_path, f"is {flash.shape[1]}x{flash.shape[0]} but "
                                             f"{ambient_path.name} is {ambient.shape[1]}x"
                                             f"{ambient.shape[0]} (mismatched sizes)")
            ambient = crop_resize(ambient, params.height, params.width)
            flash = crop_resize(flash, params.height, params.width)
            try:
                ambient, flash, scale = normalise_pair(ambient, flash, params.clip)
            except ValueError as exc:
                raise InputError(flash_path, str(exc)) from exc
            writer.append(scene=scene, scale=scale, ambient=ambient, flash=flash)
    log.info("%s: %d scene pairs at %dx%d -> %s", root, len(scenes), params.width,
             params.height, out_path)
    return len(scenes)
