"""CLID inference: decompose frames into (A, S_F) and store them as a decomposition table.

One decomposition per frame replaces K relit copies; every later stage relights through
``lightning_pipe.relight``. Frames are streamed in batches, so memory is bounded by the
batch size whatever the sequence length.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from lightning_pipe.clid.calibrate import apply_calibration
from lightning_pipe.clid.checkpoint import load_model
from lightning_pipe.clid.config import model_config
from lightning_pipe.clid.denoise import denoise_decomposition
from lightning_pipe.clid.model import CLIDNet
from lightning_pipe.clid.stereo import StereoMatch, consistent_right, right_view_disparity
from lightning_pipe.clid.train import resolve_device
from lightning_pipe.digest import file_sha256
from lightning_pipe.errors import InputError, refuse_non_finite
from lightning_pipe.frames import FrameTable
from lightning_pipe.imaging import linear_to_gray8
from lightning_pipe.relight import decomposition_writer
from lightning_pipe.sensor import SensorModel

log = logging.getLogger(__name__)
Denoise = tuple[SensorModel, int]

FLOAT16_MAX = 65000.0
# Keys the table writers set themselves; copying them from the frame table would corrupt the output.
_RESERVED_METADATA = {"schema_version", "kind", "package_version", "arrays", "height", "width",
                      "stereo"}


@torch.inference_mode()
def decompose(model: CLIDNet, images: np.ndarray, levels: np.ndarray,
              device: torch.device | str = "cpu", denoise: Denoise | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Linear images (B, H, W, 3) captured at ``levels`` (B,) -> A (B, H, W, 3), S_F (B, H, W, 1).

    ``denoise`` = (sensor, window): rescale the split to the Lee-filtered capture
    (lightning_pipe.clid.denoise), so the capture's sensor noise does not pass into A.
    """
    images = np.asarray(images, dtype=np.float32)
    if images.ndim != 4 or images.shape[-1] != 3:
        raise ValueError(f"images must be (B, H, W, 3), got {images.shape}")
    x = torch.from_numpy(np.ascontiguousarray(images.transpose(0, 3, 1, 2))).to(device)
    k = torch.from_numpy(np.array(levels, dtype=np.float32).reshape(-1)).to(device)
    ambient, light = model(x, k)
    a, s = ambient.permute(0, 2, 3, 1).cpu().numpy(), light.permute(0, 2, 3, 1).cpu().numpy()
    calibration = getattr(model, "rho_calibration", None)
    if calibration:
        a, s = apply_calibration(a, s, model.light_colour.detach().cpu().numpy(),
                                 np.asarray(levels, dtype=np.float32).reshape(-1), images,
                                 calibration)
    if denoise is not None:
        a, s = denoise_decomposition(images, a, s, denoise[0], denoise[1])
    return a, s


def denoise_setting(cfg: Mapping[str, Any], metadata: Mapping[str, Any] | None,
                    source: str | Path) -> Denoise | None:
    """(sensor, window) when ``clid.denoise.enabled``; the sensor from the data's metadata."""
    if not cfg["denoise"]["enabled"]:
        return None
    raw = (metadata or {}).get("sensor")
    try:
        sensor = SensorModel.from_json(raw) if raw else SensorModel()
    except (TypeError, ValueError) as exc:
        raise InputError(source, f"unusable sensor metadata ({exc})") from exc
    return sensor, int(cfg["denoise"]["window"])


def check_frames(frames: FrameTable, right: bool) -> None:
    """Refuse a frame table whose levels are not light levels (its images' shapes
    FrameTable itself checks: linear RGB at the table's size, both cameras of a stereo one)."""
    if right and "image_right" not in frames.table.arrays:
        raise InputError(frames.path, "has no array column 'image_right'")
    levels = frames.levels
    if not np.all(np.isfinite(levels)) or levels.min(initial=0) < 0 or levels.max(initial=0) > 1:
        raise InputError(frames.path, "column 'level' must hold light levels in [0, 1]")
    if len(levels) and levels.min() < 0.05:
        log.warning("%s: frames captured at level %.2f; CLID cannot separate the onboard "
                    "light from ambient at (near) zero light", frames.path, levels.min())


def check_image_size(source: str | Path, height: int, width: int,
                     meta: Mapping[str, Any]) -> None:
    """Refuse images CLID cannot run at its training pixel density: smaller than the
    training images, not (close to) a whole multiple of their height, or of another aspect
    ratio (another field of view). Such frames would be decomposed at a density the network
    never saw, silently."""
    size = meta.get("image_size")
    if not size:
        return
    train_h, train_w = int(size[0]), int(size[1])
    ratio = height / train_h
    if ratio < 0.75 or abs(ratio - round(ratio)) > 0.25:
        raise InputError(source, f"images are {height}x{width}; the CLID model was trained on "
                                 f"{train_h}x{train_w} and runs only on whole multiples of that "
                                 "size (same field of view)")
    if abs((width / height) / (train_w / train_h) - 1.0) > 0.15:
        raise InputError(source, f"images are {height}x{width}, aspect ratio "
                                 f"{width / height:.2f}; the CLID model was trained on "
                                 f"{train_h}x{train_w} ({train_w / train_h:.2f})")


def match_training_resolution(model: CLIDNet, meta: Mapping[str, Any], height: int) -> int:
    """Set the model's input pooling for frames of ``height`` (see CLIDNet.match_resolution)."""
    size = meta.get("image_size")
    scale = model.match_resolution(height, int(size[0]) if size else None)
    if scale != model.config.scale:
        log.info("frames are %d px high, training images %s: U-Net input pooled %dx",
                 height, size[0] if size else "?", scale)
    return scale


def iter_decomposed(model: CLIDNet, frames: FrameTable, batch_size: int, device: torch.device,
                    right: bool = False, keep_images: bool = False,
                    denoise: Denoise | None = None, consistent: StereoMatch | None = None,
                    stats: list[dict[str, float]] | None = None
                    ) -> Iterator[dict[str, np.ndarray]]:
    """Stream {frame_index, timestamp_ns, level, ambient, light[, *_right][, image]} per batch.

    ``consistent``: re-split each right frame with the left one's flash share
    (:mod:`lightning_pipe.clid.stereo`); its per-frame diagnostics go to ``stats``.
    """
    names = ["frame_index", "timestamp_ns", "level", "image"] + (["image_right"] if right else [])
    for batch in frames.table.iter_batches(names, batch_size):
        refuse_non_finite(frames.path, batch["frame_index"], "frame",
                          **{name: batch[name] for name in names[3:]})
        out = {k: batch[k] for k in names[:3]}
        if keep_images:
            out["image"] = batch["image"].astype(np.float32)
        out["ambient"], out["light"] = decompose(model, batch["image"], batch["level"], device,
                                                 denoise)
        if right:
            out["ambient_right"], out["light_right"] = decompose(
                model, batch["image_right"], batch["level"], device, denoise)
            if consistent is not None:
                make_right_consistent(out, batch["image"], batch["image_right"],
                                      model.light_colour.detach().cpu().numpy(), consistent,
                                      stats)
        yield out


def make_right_consistent(out: dict[str, np.ndarray], left: np.ndarray, right: np.ndarray,
                          colour: np.ndarray, match: StereoMatch,
                          stats: list[dict[str, float]] | None = None) -> None:
    """Replace the batch's right decomposition by its left-right consistent split, in place
    (frames captured without onboard light have no flash share and stay as they are)."""
    left8, right8 = linear_to_gray8(left), linear_to_gray8(right)
    for i, level in enumerate(np.asarray(out["level"], np.float64)):
        if level <= 0:
            continue
        disparity = right_view_disparity(left8[i], right8[i], match)
        a, s, frame_stats = consistent_right(out["ambient"][i], out["light"][i],
                                             out["ambient_right"][i], out["light_right"][i],
                                             colour, float(level), disparity)
        out["ambient_right"][i], out["light_right"][i] = a, s
        if stats is not None:
            stats.append(frame_stats)


def recording_level(frames: FrameTable) -> float | None:
    """The light level a frame table was recorded at (its metadata, else the median of its
    frames' levels): the level whose noise a decomposition of it carries."""
    level = frames.metadata.get("capture_level")
    if level is None and len(frames):
        return float(np.median(frames.levels))
    return None if level is None else float(level)


def relight_sequence(model_path: str | Path, frames_path: str | Path, out_path: str | Path,
                     cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Decompose every frame of a frame table into a decomposition table at ``out_path``."""
    device = resolve_device(cfg["device"])
    # the params say which architecture the workflow trained: refuse any other
    model, meta = load_model(model_path, expected=model_config(cfg), device=device)
    frames = FrameTable(frames_path)
    right = bool(cfg["relight"]["right"]) and frames.stereo
    check_frames(frames, right)
    check_image_size(frames.path, frames.height, frames.width, meta)
    scale = match_training_resolution(model, meta, frames.height)
    denoise = denoise_setting(cfg, frames.metadata, frames.path)
    consistent_cfg = cfg["relight"]["stereo_consistent"]
    consistent = StereoMatch(int(consistent_cfg["max_disparity"]), int(consistent_cfg["block"])) \
        if right and consistent_cfg["enabled"] else None
    if consistent is not None and not consistent.fits(frames.width):
        raise InputError(frames.path, f"is {frames.width} px wide, too narrow for "
                                      f"clid.relight.stereo_consistent.max_disparity "
                                      f"{consistent.max_disparity} (block {consistent.block}): "
                                      "lower it or set enabled: false")
    colour = [float(c) for c in model.light_colour.detach().cpu()]
    metadata = {k: v for k, v in frames.metadata.items() if k not in _RESERVED_METADATA}
    capture_level = recording_level(frames)
    metadata.update({
        "light_colour": colour,
        "model_sha256": file_sha256(model_path),
        "capture_level": capture_level,
        "clid_input_scale": scale,
        "clid_denoise_window": denoise[1] if denoise else None,
        "stereo_consistent": None if consistent is None else
        {"max_disparity": consistent.max_disparity, "block": consistent.block},
        "frames_source": {"path": str(frames_path), "sha256": file_sha256(frames_path)},
    })
    batch_size = int(cfg["relight"]["batch_size"])
    with decomposition_writer(out_path, frames.height, frames.width, metadata, stereo=right,
                              light_channels=model.config.light_channels) as writer, \
            tqdm(total=len(frames), desc="clid relight", unit="frame", leave=False) as bar:
        stats: list[dict[str, float]] = []
        for out in iter_decomposed(model, frames, batch_size, device, right, denoise=denoise,
                                   consistent=consistent, stats=stats):
            for name in ("ambient", "light", "ambient_right", "light_right"):
                if name in out:
                    out[name] = np.clip(out[name], 0.0, FLOAT16_MAX)
            for i in range(len(out["frame_index"])):
                writer.append(**{k: v[i] for k, v in out.items() if k != "level"})
            bar.update(len(out["frame_index"]))
    log.info("%s: %d frames decomposed%s -> %s", frames_path, len(frames),
             " (stereo)" if right else "", out_path)
    summary: dict[str, Any] = {"frames": len(frames), "stereo": right, "light_colour": colour}
    if stats:
        summary["stereo_consistent"] = {
            key: float(np.nanmedian([s[key] for s in stats]))
            for key in ("matched_fraction", "share_disagreement_median")}
        log.info("left-right consistent split: median %.0f %% of right pixels matched; the "
                 "views' flash shares disagreed there by %.3f (median)",
                 100 * summary["stereo_consistent"]["matched_fraction"],
                 summary["stereo_consistent"]["share_disagreement_median"])
    return summary
