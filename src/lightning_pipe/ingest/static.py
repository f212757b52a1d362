"""RAW stills of static scenes -> ``results/ingest/static.parquet`` (kind ``static``).

``data/static/manifest.json`` names the scenes, levels and size; each scene holds
``level_LLL.dng`` (LLL = percent) and, from the simulator, ground truth ``ambient.exr`` and
``light.exr``. DNGs are decoded by LibRaw and demosaiced by the same function as bag frames.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.atomic import refuse_overwriting_inputs
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.formats.demosaic import decode_linear
from lightning_pipe.formats.dng import RawStill, read_dng
from lightning_pipe.formats.encodings import bayer_encoding, lookup
from lightning_pipe.formats.exr import read_exr
from lightning_pipe.ingest.params import build_sensor
from lightning_pipe.params import sensor_overrides
from lightning_pipe.sensor import SensorModel
from lightning_pipe.store import ArraySpec, TensorTableWriter

log = logging.getLogger(__name__)

STATIC_KIND = "static"
STATIC_PARAMS = {"sensor", "scenes"}
GROUND_TRUTH = (("ambient_gt", "ambient.exr"), ("light_gt", "light.exr"))


@dataclass(frozen=True)
class Manifest:
    scenes: list[str]
    levels: list[float]   # fractions in [0, 1]
    height: int
    width: int
    sensor: dict[str, Any]

    @staticmethod
    def level_file(level: float) -> str:
        return f"level_{round(level * 100):03d}.dng"


def read_manifest(path: Path) -> Manifest:
    """Parse and check ``manifest.json``; levels may be fractions or percents (any > 1)."""
    if not path.is_file():
        raise InputError(path, "manifest does not exist")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not valid JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise InputError(path, "manifest must be a JSON object")
    missing = [k for k in ("scenes", "levels", "height", "width") if k not in data]
    if missing:
        raise InputError(path, f"manifest lacks {missing}")
    scenes, levels = data["scenes"], data["levels"]
    if not isinstance(scenes, list) or not scenes or not all(
            isinstance(s, str) and s and "/" not in s and "\\" not in s and s not in (".", "..")
            for s in scenes):
        raise InputError(path, f"'scenes' must be a non-empty list of names, got {scenes!r}")
    if len(set(scenes)) != len(scenes):
        raise InputError(path, "'scenes' lists a scene twice")
    if not isinstance(levels, list) or not levels or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in levels):
        raise InputError(path, f"'levels' must be a non-empty list of numbers, got {levels!r}")
    fractions = [v / 100.0 for v in levels] if max(levels) > 1 else [float(v) for v in levels]
    if not all(0.0 <= v <= 1.0 for v in fractions) or len(set(fractions)) != len(fractions):
        raise InputError(path, f"'levels' must be distinct values in [0, 1] (or percent), "
                               f"got {levels!r}")
    files = [Manifest.level_file(v) for v in fractions]
    if len(set(files)) != len(files):
        raise InputError(path, f"'levels' {levels!r} name one still file twice ({files}): "
                               "levels are stored at whole percent")
    height, width = data["height"], data["width"]
    if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in (height, width)):
        raise InputError(path, f"'height' and 'width' must be positive integers, got "
                               f"{height!r}, {width!r}")
    sensor = data.get("sensor") or {}
    if not isinstance(sensor, dict):
        raise InputError(path, "'sensor' must be a mapping of sensor fields")
    return Manifest(list(scenes), sorted(fractions), height, width, sensor)


def _select_scenes(manifest: Manifest, params: Mapping[str, Any]) -> list[str]:
    wanted = params.get("scenes")
    if wanted is None:
        return manifest.scenes
    if not isinstance(wanted, list) or not all(isinstance(s, str) for s in wanted) or not wanted:
        raise ConfigError("scenes", f"must be a non-empty list of scene names, got {wanted!r}")
    unknown = [s for s in wanted if s not in manifest.scenes]
    if unknown:
        raise ConfigError("scenes", f"{unknown} not in the manifest's scenes {manifest.scenes}")
    return list(wanted)


def ingest_static(root: str | Path, out_path: str | Path, params: Mapping[str, Any]) -> int:
    """Write the static table; returns the number of rows."""
    from tqdm import tqdm

    unknown = sorted(set(params) - STATIC_PARAMS)
    if unknown:
        raise ConfigError(unknown[0], f"unknown parameter; known: {sorted(STATIC_PARAMS)}")
    root = Path(root)
    manifest = read_manifest(root / "manifest.json")
    scenes = _select_scenes(manifest, params)
    overrides = sensor_overrides(params)

    # Every file is checked for existence before any pixel is decoded.
    for scene in scenes:
        for level in manifest.levels:
            path = root / scene / manifest.level_file(level)
            if not path.is_file():
                raise InputError(path, f"RAW still of scene '{scene}' at level {level:g} "
                                       "is missing")
        present = [(root / scene / name).is_file() for _, name in GROUND_TRUTH]
        if any(present) and not all(present):
            raise InputError(root / scene, "has only one of ambient.exr and light.exr")
    # --out inside the dataset must not replace one of its own files (the manifest, a still)
    inputs = [root / "manifest.json"] + [root / scene / manifest.level_file(level)
                                         for scene in scenes for level in manifest.levels]
    inputs += [root / scene / name for scene in scenes for _, name in GROUND_TRUTH]
    refuse_overwriting_inputs([p for p in inputs if p.exists()], [out_path])

    first_path = root / scenes[0] / manifest.level_file(manifest.levels[0])
    first = read_dng(first_path)
    sensor = _static_sensor(first_path, first, overrides, manifest.sensor)
    shape = (manifest.height, manifest.width, 3)
    metadata = {"height": manifest.height, "width": manifest.width, "scenes": scenes,
                "levels": manifest.levels, "sensor": sensor.to_json(),
                "root": str(root)}
    rows = 0
    with TensorTableWriter(out_path, STATIC_KIND, [ArraySpec("image", shape, "float32")],
                           {"scene": "string", "role": "string", "level": "float32"},
                           metadata, rows_per_group=8) as writer:
        for scene in tqdm(scenes, desc="static", unit="scene", leave=False):
            for level in manifest.levels:
                path = root / scene / manifest.level_file(level)
                still = first if path == first_path else read_dng(path)
                image = _decode_still(path, still, first, sensor, shape)
                writer.append(scene=scene, role="capture", level=level, image=image)
                rows += 1
            for role, name in GROUND_TRUTH:
                path = root / scene / name
                if not path.is_file():
                    continue
                image = read_exr(path)
                if image.shape != shape:
                    raise InputError(path, f"is {image.shape[1]}x{image.shape[0]}, the "
                                           f"manifest says {manifest.width}x{manifest.height} "
                                           "(mismatched sizes)")
                writer.append(scene=scene, role=role, level=float("nan"), image=image)
                rows += 1
    log.info("%s: %d scenes, %d rows -> %s", root, len(scenes), rows, out_path)
    return rows


def _static_sensor(path: Path, still: RawStill, overrides: Mapping[str, float],
                   recorded: Mapping[str, Any]) -> SensorModel:
    from_file = {**recorded, "black_level": still.black_level, "white_level": still.white_level}
    return build_sensor(path, overrides, from_file, still.cfa, log)


def _decode_still(path: Path, still: RawStill, first: RawStill, sensor: SensorModel,
                  shape: tuple[int, int, int]) -> np.ndarray:
    """Linear RGB of one still, refusing stills that disagree with the first one."""
    if still.mosaic.shape != shape[:2]:
        raise InputError(path, f"is {still.mosaic.shape[1]}x{still.mosaic.shape[0]}, the "
                               f"manifest says {shape[1]}x{shape[0]} (mismatched sizes)")
    if (still.cfa, still.black_level, still.white_level) != (
            first.cfa, first.black_level, first.white_level):
        raise InputError(path, f"CFA/black/white {still.cfa}/{still.black_level}/"
                               f"{still.white_level} differ from the first still's "
                               f"{first.cfa}/{first.black_level}/{first.white_level}")
    spec = lookup(bayer_encoding(still.cfa, 16))
    assert spec is not None
    return decode_linear(still.mosaic, spec, sensor.black_level, sensor.white_level)
