"""Small synthetic CLID inputs (A + k·S scenes with known S) for tests, benches and smoke runs.

Not the project's simulator (``lightning_pipe.sim`` renders the virtual robot): just enough
structure — textured coloured albedo, smooth ambient shading, a co-located light with
distance fall-off and a vignetted cone, glossy highlights that saturate at full power — to
exercise and measure CLID without the rest of the pipeline. Tables are written in the
formats of ``docs/formats.md`` with the shared writers.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter

from lightning_pipe.frames import frame_writer
from lightning_pipe.sensor import SensorModel
from lightning_pipe.store import ArraySpec, TensorTableWriter

STATIC_LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)
LIGHT_COLOUR = np.array([1.0, 0.93, 0.82], dtype=np.float32)


def _smooth_field(rng: np.random.Generator, h: int, w: int, sigma: float) -> np.ndarray:
    field = gaussian_filter(rng.standard_normal((h, w)), sigma, mode="reflect")
    return (field - field.min()) / (np.ptp(field) + 1e-9)


def synthetic_scene(rng: np.random.Generator, height: int, width: int,
                    ambient_level: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth (A, S) of one scene, linear float32 (H, W, 3); image at k is A + k·S."""
    h, w = height, width
    scale = max(h, w) / 160.0
    # Albedo: coloured patches over a coloured base, plus fine texture (for keypoints).
    albedo = np.ones((h, w, 3)) * rng.uniform(0.15, 0.6, size=3)
    yy, xx = np.mgrid[0:h, 0:w]
    for _ in range(rng.integers(4, 10)):
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
        ry, rx = rng.uniform(0.05, 0.3) * h, rng.uniform(0.05, 0.3) * w
        mask = (np.abs(yy - cy) < ry) & (np.abs(xx - cx) < rx) if rng.random() < 0.5 \
            else ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 < 1.0
        albedo[mask] = rng.uniform(0.05, 0.9, size=3)
    texture = gaussian_filter(rng.standard_normal((h, w)), 0.8 * scale)
    albedo *= np.clip(1.0 + 0.6 * texture / (np.std(texture) + 1e-9) * 0.35, 0.3, 1.7)[..., None]
    albedo = np.clip(albedo, 0.02, 0.95)
    # Geometry: a tilted plane with a few nearer boxes; the light falls off as 1/d² and
    # with the cone of the lamp.
    ramp = yy / h if rng.random() < 0.5 else 1.0 - yy / h
    depth = 1.0 + rng.uniform(0.5, 2.0) * ramp
    for _ in range(rng.integers(1, 4)):
        y0, x0 = rng.integers(0, h), rng.integers(0, w)
        depth[y0:y0 + rng.integers(h // 6, h // 2), x0:x0 + rng.integers(w // 6, w // 2)] = \
            rng.uniform(0.6, 1.2)
    depth = gaussian_filter(depth, 0.7 * scale)
    r2 = ((yy - h / 2) / (0.6 * h)) ** 2 + ((xx - w / 2) / (0.6 * w)) ** 2
    cone = np.exp(-r2)
    shading = cone / depth**2
    light_strength = rng.uniform(0.35, 0.8) / np.percentile(shading, 90)
    flash = albedo * (light_strength * shading)[..., None]
    # Glossy highlights: bright spots of light colour on a few patches (saturate at k=1).
    gloss = np.zeros((h, w))
    for _ in range(rng.integers(0, 4)):
        cy, cx = rng.uniform(0.2, 0.8) * h, rng.uniform(0.2, 0.8) * w
        gloss += rng.uniform(0.5, 1.5) * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2)
                                                / (2 * (rng.uniform(1.5, 4) * scale) ** 2))
    light = (flash + gloss[..., None]) * LIGHT_COLOUR
    # Ambient: smooth shading from one side, warm or cool, at a scene-dependent level.
    level = rng.uniform(0.03, 0.3) if ambient_level is None else ambient_level
    ambient_colour = np.array([1.0, 0.9, 0.75]) if rng.random() < 0.5 else np.array([0.8, 0.9, 1.0])
    side = np.clip((xx / w) if rng.random() < 0.5 else 1.0 - xx / w, 0.0, 1.0)
    ambient_shading = level * (0.25 + 0.75 * (0.6 * side + 0.4 * _smooth_field(rng, h, w, 12 * scale)))
    ambient = albedo * ambient_shading[..., None] * ambient_colour
    return ambient.astype(np.float32), light.astype(np.float32)


def write_static_table(path: str | Path, scenes: int, height: int, width: int, seed: int = 0,
                       levels: Sequence[float] = STATIC_LEVELS, ground_truth: bool = True,
                       sensor: SensorModel | None = None) -> None:
    """A ``static`` table: noisy captures A + k·S through the sensor (mosaic, noise,
    demosaic: the path of a simulated DNG still), plus GT rows."""
    from lightning_pipe.sim.robot import capture_dn, decode

    sensor = sensor or SensorModel()
    rng = np.random.default_rng(seed)
    names = [f"scene{i:03d}" for i in range(scenes)]
    meta = {"height": height, "width": width, "scenes": names, "levels": list(levels),
            "sensor": sensor.to_json()}
    scalars = {"scene": "string", "role": "string", "level": "float32"}
    with TensorTableWriter(path, "static", [ArraySpec("image", (height, width, 3), "float32")],
                           scalars, meta) as writer:
        for name in names:
            ambient, light = synthetic_scene(rng, height, width)
            for k in levels:
                writer.append(scene=name, role="capture", level=float(k),
                              image=decode(capture_dn(ambient, light, float(k), sensor, rng),
                                           sensor))
            if ground_truth:
                writer.append(scene=name, role="ambient_gt", level=float("nan"), image=ambient)
                writer.append(scene=name, role="light_gt", level=float("nan"), image=light)


def write_mit_table(path: str | Path, scenes: int, height: int, width: int, seed: int = 0) -> None:
    """A ``mit_pairs`` table of noise-free (ambient, flash) pairs scaled like ingest does."""
    rng = np.random.default_rng(seed)
    meta = {"height": height, "width": width, "mip": 2, "root": "synthetic"}
    arrays = [ArraySpec("ambient", (height, width, 3), "float32"),
              ArraySpec("flash", (height, width, 3), "float32")]
    with TensorTableWriter(path, "mit_pairs", arrays, {"scene": "string"}, meta) as writer:
        for i in range(scenes):
            ambient, light = synthetic_scene(rng, height, width)
            flash = ambient + light * rng.uniform(0.5, 1.5)
            scale = 0.9 / max(float(np.percentile(flash, 99.9)), 1e-6)
            writer.append(scene=f"mit{i:03d}", ambient=ambient * scale, flash=flash * scale)


def write_sequence_tables(directory: str | Path, frames: int, height: int, width: int,
                          seed: int = 0, capture_level: float = 0.5, stereo: bool = False,
                          references: Sequence[float] = (0.0, 1.0)) -> dict[str, Path]:
    """Frame tables ``capture``, ``ref000``, ``ref100`` of a camera panning over one scene.

    Returns {name: path}. The same ground-truth scene is recorded at each level, so the
    relit capture can be compared with the references frame by frame.
    """
    directory = Path(directory)
    rng = np.random.default_rng(seed)
    big_w = width + 2 * frames
    ambient, light = synthetic_scene(rng, height, big_w)
    sensor = SensorModel()
    meta_base = {"intrinsics": {"fx": 0.8 * width, "fy": 0.8 * width, "cx": width / 2,
                                "cy": height / 2},
                 "baseline_m": 0.1 if stereo else 0.0, "sensor": sensor.to_json(),
                 "encoding": "bayer_rggb16", "topics": {}, "source": {"path": "synthetic"},
                 "association_tolerance_ns": 0, "frames_total": frames, "frames_dropped_unposed": 0}
    out = {}
    for name, level in [("capture", capture_level)] + [(f"ref{round(k * 100):03d}", k)
                                                        for k in references]:
        path = directory / f"{name}.parquet"
        with frame_writer(path, height, width, {**meta_base, "capture_level": level},
                          stereo=stereo) as writer:
            for t in range(frames):
                x0 = 2 * t
                img = ambient[:, x0:x0 + width] + level * light[:, x0:x0 + width]
                row = {"frame_index": t, "timestamp_ns": t * 100_000_000, "level": level,
                       "tx": 0.01 * t, "ty": 0.0, "tz": 0.0, "qx": 0.0, "qy": 0.0, "qz": 0.0,
                       "qw": 1.0, "image": sensor.record(img, rng)}
                if stereo:
                    xr = x0 + 1
                    row["image_right"] = sensor.record(
                        ambient[:, xr:xr + width] + level * light[:, xr:xr + width], rng)
                writer.append(**row)
        out[name] = path
    return out
