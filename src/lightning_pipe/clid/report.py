"""``relight-eval``: files in, tables and the figure out (the I/O around clid.evaluate)."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lightning_pipe.atomic import write_text_atomic
from lightning_pipe.capture import recording_seed, sensor_from_metadata
from lightning_pipe.clid import evaluate as ev
from lightning_pipe.clid.checkpoint import load_model
from lightning_pipe.clid.config import model_config
from lightning_pipe.clid.data import load_static
from lightning_pipe.clid.infer import (
    check_frames,
    check_image_size,
    decompose,
    denoise_setting,
    iter_decomposed,
    match_training_resolution,
    recording_level,
)
from lightning_pipe.clid.train import resolve_device
from lightning_pipe.errors import InputError
from lightning_pipe.frames import FrameTable
from lightning_pipe.levels import level_key
from lightning_pipe.tables import write_table

log = logging.getLogger(__name__)

FIDELITY_STEM = "relighting"
SEQUENCE_STEM = "relighting_sequences"
CONSISTENCY_STEM = "relighting_consistency"
SEQUENCE_COLUMNS = ["sequence", "reference", "method", "keypoints_relit", "keypoints_ref",
                    "keypoints_change_pct", "intensity_relit", "intensity_ref",
                    "intensity_change_pct"]


def heldout_scenes(meta: Mapping[str, Any], available: Sequence[str], model_path: str | Path
                   ) -> list[str]:
    """The checkpoint's held-out scenes (all scenes for a model that never saw static data)."""
    split = meta.get("split")
    if not split:
        log.warning("%s has no train/held-out split (not fine-tuned): evaluating on all %d "
                    "static scenes, none of which it was trained on", model_path, len(available))
        return list(available)
    missing = sorted(set(split["heldout"]) - set(available))
    if missing:
        raise InputError(model_path, f"held-out scenes {missing} are not in the static table")
    return list(split["heldout"])


def run_evaluation(model_path: str | Path, static_path: str | Path,
                   sequences: Sequence[tuple[str, Path, Path, Path]], out_dir: str | Path,
                   figure_path: str | Path | None, cfg: Mapping[str, Any]) -> dict[str, Path]:
    """Write relighting.{csv,md,tex}, relighting_pairs.csv, relighting_sequences.* and the figure."""
    ecfg = cfg["eval"]
    device = resolve_device(cfg["device"])
    # the params say which architecture the workflow trained: refuse any other
    model, meta = load_model(model_path, expected=model_config(cfg), device=device)
    colour = model.light_colour.detach().cpu().numpy()
    scenes = load_static(static_path)
    h, w = scenes.images[0].shape[1:3]
    check_image_size(static_path, int(h), int(w), meta)
    held = heldout_scenes(meta, scenes.names, model_path)
    scenes = scenes.subset(held)
    transitions = ecfg["transitions"]
    captured = {level_key(k) for k in scenes.levels[0]}
    usable = [t for t in transitions if level_key(t[0]) in captured and level_key(t[1]) in captured]
    if not usable:
        raise InputError(static_path, f"no transition of {transitions} is between captured levels")
    # Check every sequence before any output is written.
    seq_tables: list[tuple[str, FrameTable, FrameTable, FrameTable]] = []
    for name, *paths in sequences:
        tables = (FrameTable(paths[0]), FrameTable(paths[1]), FrameTable(paths[2]))
        check_frames(tables[0], right=False)
        check_image_size(tables[0].path, tables[0].height, tables[0].width, meta)
        for table in tables:
            if len(table) == 0:
                raise InputError(table.path, "holds no frames")
        seq_tables.append((name, *tables))

    static_denoise = denoise_setting(cfg, {"sensor": scenes.sensor.to_json()}, static_path)

    def decompose_fn(images: np.ndarray, levels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return decompose(model, images, levels, device, static_denoise)

    match_training_resolution(model, meta, scenes.images[0].shape[1])
    methods = ev.static_predictors(scenes, decompose_fn, colour, sorted(captured))
    pairs = ev.fidelity_pairs(scenes, usable, methods)
    table = ev.summarise_fidelity(pairs, usable)
    consistency_levels = [k for k in ev.CONSISTENCY_LEVELS if round(k, 4) in captured]
    consistency = ev.summarise_consistency(
        ev.consistency_rows(scenes, decompose_fn, colour, consistency_levels)
        if len(consistency_levels) >= 2 else pd.DataFrame())
    batch = int(ecfg["batch_size"])
    features = int(ecfg["orb_features"])
    seed = int(cfg["seed"])  # the score caches' capture seed (SLAM's slam.seed: 0 too by default)
    rows: list[dict[str, Any]] = []
    for name, capture, ref0, ref100 in seq_tables:
        refs = {0.0: ev.reference_stats(ref0.path, features, batch),
                1.0: ev.reference_stats(ref100.path, features, batch)}
        match_training_resolution(model, meta, capture.height)
        denoise = denoise_setting(cfg, capture.metadata, capture.path)
        camera = ev.SequenceCamera(
            sensor=sensor_from_metadata(capture.metadata, str(capture.path)),
            seed=recording_seed(seed, capture.metadata),
            carried_level=None if denoise else recording_level(capture))
        components = ((b["frame_index"], b["image"], b["level"], b["ambient"], b["light"])
                      for b in iter_decomposed(model, capture, batch, device, keep_images=True,
                                               denoise=denoise))
        relit = ev.relit_stats(components, colour, [0.0, 1.0], features, camera)
        rows += ev.sequence_rows(name, relit, refs)
    seq_df = ev.with_means(rows)
    # Everything is computed: now write (each file atomically).
    out_dir = Path(out_dir)
    written: dict[str, Path] = {}
    caption = (f"Relighting fidelity on {len(held)} held-out static scenes (PSNR/SSIM on "
               "gamma-encoded [0,1] RGB; ΔLum on mean linear luminance); mean and std over "
               "pairs. psnr_db/ssim/dlum_pct: against the noisy capture at the target level "
               "(what a camera records, the paper's Table I); *_vs_noise_free: against the "
               "simulator's noise-free clip(A + k·S)")
    for path in write_table(table, out_dir / FIDELITY_STEM, caption=caption):
        written[path.name] = path
    levels_text = "/".join(f"{round(k * 100)}" for k in consistency_levels)
    consistency_caption = (
        f"Physical consistency on the same held-out scenes, each captured at {levels_text} %: "
        "median over scenes of the relative disagreement of ρ = A/(S_F·C_F) between captures "
        "(0 = one ρ per scene point), fraction of scenes whose predicted ambient share rises "
        "as k falls, mean shares, and the logit correlation of the 50 % share with the truth")
    for path in write_table(consistency, out_dir / CONSISTENCY_STEM, caption=consistency_caption):
        written[path.name] = path
    pairs_path = out_dir / f"{FIDELITY_STEM}_pairs.csv"
    write_text_atomic(pairs_path, pairs.to_csv(index=False))
    written[pairs_path.name] = pairs_path
    clid_all = table[(table["method"] == "CLID") & (table["transition"] == "All")]
    if not clid_all.empty:
        r = clid_all.iloc[0]
        log.info("CLID on held-out scenes: PSNR %.2f ± %.2f dB, SSIM %.3f ± %.3f, ΔLum %.1f ± %.1f %%",
                 r.psnr_db, r.psnr_db_std, r.ssim, r.ssim_std, r.dlum_pct, r.dlum_pct_std)

    if seq_df.empty:  # no sequences given: still write the (empty) table for the workflow
        seq_df = pd.DataFrame(columns=SEQUENCE_COLUMNS)
    seq_caption = ("Relit capture frames vs. reference recordings: change in mean ORB "
                   "keypoint count and mean intensity (%)")
    for path in write_table(seq_df, out_dir / SEQUENCE_STEM, caption=seq_caption):
        written[path.name] = path
    if figure_path is not None:
        _figure(figure_path, model, meta, device, colour, scenes, seq_tables,
                int(ecfg["figure_steps"]), cfg)
        written["figure"] = Path(figure_path)
    return written


def _figure(path: str | Path, model, meta, device, colour: np.ndarray, scenes, seq_tables,
            steps: int, cfg: Mapping[str, Any] | None = None) -> None:
    """The middle frame of the first sequence, else the first held-out scene near 50 %."""
    if seq_tables:
        name, capture = seq_tables[0][0], seq_tables[0][1]
        row = len(capture) // 2
        image = capture.images([row])[0]
        level = float(capture.levels[row])
        title = f"CLID relighting: {name}, frame {row}"
        metadata = capture.metadata
    else:
        scene = scenes.names[0]
        levels = scenes.levels[0]
        level = float(levels[np.argmin(np.abs(levels - 0.5) + (levels == 0))])
        image = scenes.capture(scene, level)
        title = f"CLID relighting: static scene {scene}"
        metadata = {"sensor": scenes.sensor.to_json()}
    match_training_resolution(model, meta, image.shape[0])
    ambient, light = decompose(model, image[None], np.array([level]), device,
                               denoise_setting(cfg, metadata, path) if cfg is not None else None)
    ev.relighting_figure(path, image, level, ambient[0], light[0], colour, steps, title)


def write_model_comparison(tables: Mapping[str, str | Path], out_stem: str | Path) -> list[Path]:
    """``relighting-models``: the Table I CSVs of several CLID configurations (name -> path,
    the default first) into one table ``out_stem``.{csv,md,tex}."""
    frames: dict[str, pd.DataFrame] = {}
    for name, path in tables.items():
        try:
            frames[name] = pd.read_csv(path)
        except (OSError, ValueError, pd.errors.ParserError) as exc:
            raise InputError(path, f"not a readable Table I ({exc})") from exc
    try:
        table = ev.compare_models(frames)
    except ev.ComparisonError as exc:
        raise InputError(tables[exc.name], exc.problem) from exc
    caption = ("Table I for each CLID configuration on the same held-out stills (PSNR/SSIM on "
               "gamma-encoded RGB against the noisy capture at the target level; *_vs_noise_free: "
               "against the noise-free recorded image), then the naive rescale and the ground "
               "truth for scale")
    return write_table(table, out_stem, caption=caption)

