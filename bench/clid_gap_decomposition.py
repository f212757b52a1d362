# SPDX-License-Identifier: GPL-3.0-or-later
"""Analysis: which part of CLID's split costs Table I, and in which metric space.

Table I's weak rows are the transitions to 0 % (about 20–23 dB against 27–31 dB for the
others). A relit image at 0 % is the ambient alone, so those rows measure how much of each
pixel's light CLID calls ambient. That error has three parts, and this script removes each
with the simulator's truth while keeping the rest of CLID's split as the pipeline computes
it (calibration and Lee filter included, as ``relight-eval`` runs them):

- ``clipped``: the pixels the input capture saturated (any channel ≥ 0.98) carry no share
  information; replace the relit image there by the noise-free recorded target.
- ``scale``: the image-level share. CLID's ρ = A / (S_F·C_F) map multiplied by one factor
  per image, exp(median log ρ_true − median log ρ_CLID) over the unclipped pixels, and the
  capture split again with it (A' = T·ρ'/(ρ' + k), T = A + k·S_F·C_F as CLID reconstructs
  the capture), so the pattern within the image stays CLID's.
- ``scale+clipped``: both; ``exact``: ρ_true at every pixel with the same T (the split's
  ceiling for this capture, noise and all).

Each is scored against the noisy capture at the target level (Table I's metric) in two
spaces: gamma-encoded [0, 1] RGB (this project's Table I, ``clid.evaluate``) and linear
[0, 1] RGB, where a dark target's small absolute errors give a high PSNR (the pattern of the
paper's Table I, whose →0 rows have its highest PSNR and its lowest SSIM).

Run it in a finished main job's directory (one core, about two minutes):

    .venv/bin/python bench/clid_gap_decomposition.py
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import yaml
from skimage.metrics import peak_signal_noise_ratio, structural_similarity
from tqdm import tqdm

from lightning_pipe.clid import evaluate as ev
from lightning_pipe.clid.checkpoint import load_model
from lightning_pipe.clid.config import model_config, parse_params
from lightning_pipe.clid.data import load_static
from lightning_pipe.clid.infer import decompose, denoise_setting, match_training_resolution
from lightning_pipe.clid.report import heldout_scenes

CLIPPED = ev.CLIPPED
EPS = 1e-6
VARIANTS = ("CLID", "clipped", "scale", "scale+clipped", "exact")


def metric_pair(pred: np.ndarray, target: np.ndarray, space: str) -> tuple[float, float]:
    """(PSNR dB capped at 60, SSIM) in ``space`` ('gamma': the project's Table I; 'linear')."""
    if space == "gamma":
        p, t = ev.display(pred), ev.display(target)
    else:
        p = np.clip(pred.astype(np.float64), 0.0, 1.0)
        t = np.clip(target.astype(np.float64), 0.0, 1.0)
    mse = float(np.mean((p - t) ** 2))
    psnr = ev.PSNR_CAP_DB if mse <= 10 ** (-ev.PSNR_CAP_DB / 10) else float(
        peak_signal_noise_ratio(t, p, data_range=1.0))
    win = min(7, *(s if s % 2 else s - 1 for s in t.shape[:2]))
    ssim = float(structural_similarity(t, p, data_range=1.0, channel_axis=-1, win_size=win))
    return psnr, ssim


def image_scale(rho_pred: np.ndarray, rho_true: np.ndarray, valid: np.ndarray) -> float:
    """exp(median log ρ_true − median log ρ_pred) over ``valid`` pixels and channels."""
    ok = valid & (rho_pred > EPS) & (rho_true > EPS) & np.isfinite(rho_true)
    if not ok.any():
        return 1.0
    return float(np.exp(np.median(np.log(rho_true[ok])) - np.median(np.log(rho_pred[ok]))))


def resplit(total: np.ndarray, rho: np.ndarray, k_in: float, k_out: float) -> np.ndarray:
    """The capture ``total`` split with ratio ``rho`` and relit to ``k_out`` (clipped)."""
    out = total * (rho + k_out) / np.maximum(rho + k_in, EPS)
    return np.clip(out, 0.0, 1.0)


def variant_images(total: np.ndarray, rho_pred: np.ndarray, rho_true: np.ndarray,
                   clipped: np.ndarray, clid: np.ndarray, clean: np.ndarray,
                   k_in: float, k_out: float) -> dict[str, np.ndarray]:
    """The relit image at ``k_out`` under each variant (see the module docstring)."""
    valid = ~clipped[..., None] & np.ones_like(rho_pred, dtype=bool)
    scaled = resplit(total, rho_pred * image_scale(rho_pred, rho_true, valid), k_in, k_out)
    mask = clipped[..., None]
    return {
        "CLID": clid,
        "clipped": np.where(mask, clean, clid),
        "scale": scaled,
        "scale+clipped": np.where(mask, clean, scaled),
        "exact": resplit(total, rho_true, k_in, k_out),
    }


def evaluate(root: Path, config: Path | None, spaces: tuple[str, ...]) -> pd.DataFrame:
    cfg_path = config if config is not None else root / "config.yaml"
    raw = yaml.safe_load(cfg_path.read_text()) if cfg_path.exists() else {}
    cfg = parse_params((raw or {}).get("clid") or {})
    torch.set_num_threads(1)
    model, meta = load_model(root / "results/clid/model.pt", expected=model_config(cfg),
                             device="cpu")
    colour = model.light_colour.detach().cpu().numpy()
    static_path = root / "results/ingest/static.parquet"
    scenes = load_static(static_path)
    scenes = scenes.subset(heldout_scenes(meta, scenes.names, static_path))
    match_training_resolution(model, meta, scenes.images[0].shape[1])
    denoise = denoise_setting(cfg, {"sensor": scenes.sensor.to_json()}, static_path)
    transitions = [tuple(t) for t in cfg["eval"]["transitions"]]
    rows = []
    for scene in tqdm(scenes.names, desc="scenes", unit="scene"):
        a_gt, s_gt = scenes.ambient_gt[scene], scenes.light_gt[scene]
        rho_true = a_gt / np.maximum(s_gt, EPS)
        decomposed: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        for k_in in sorted({t[0] for t in transitions}):
            image = scenes.capture(scene, k_in)
            a, s = decompose(model, image[None], np.array([k_in], np.float32), "cpu", denoise)
            decomposed[k_in] = (a[0], s[0] * colour)
        for k_in, k_out in transitions:
            ambient, flash = decomposed[k_in]
            total = ambient + np.float32(k_in) * flash
            rho_pred = ambient / np.maximum(flash, EPS)
            clipped = np.asarray((scenes.capture(scene, k_in) >= CLIPPED).any(-1))
            clean = ev.clean_target(scenes, scene, k_out)
            if clean is None:
                raise SystemExit(f"{static_path}: scene {scene} has no ground truth")
            target = scenes.capture(scene, k_out)
            clid = np.clip(ambient + np.float32(k_out) * flash, 0.0, 1.0)
            images = variant_images(total, rho_pred, rho_true, clipped, clid, clean, k_in, k_out)
            for name, pred in images.items():
                for space in spaces:
                    psnr, ssim = metric_pair(pred, target, space)
                    rows.append({"variant": name, "space": space, "scene": scene,
                                 "transition": ev.transition_name(k_in, k_out),
                                 "psnr": psnr, "ssim": ssim})
    return pd.DataFrame(rows)


def summary(pairs: pd.DataFrame) -> pd.DataFrame:
    """Mean PSNR / SSIM per (space, variant) and transition, with 'All' first."""
    parts = [pairs.assign(transition="All"), pairs]
    table = pd.concat(parts).groupby(["space", "variant", "transition"], sort=False)[
        ["psnr", "ssim"]].mean()
    return table.round(3)


def main(argv: list[str] | None = None,
         run: Callable[[Path, Path | None, tuple[str, ...]], pd.DataFrame] = evaluate) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."), help="a finished main job")
    parser.add_argument("--config", type=Path, help="the job's config (default ROOT/config.yaml)")
    parser.add_argument("--pairs-out", type=Path, help="write the per-pair rows as CSV")
    args = parser.parse_args(argv)
    pairs = run(args.root, args.config, ("gamma", "linear"))
    if args.pairs_out:
        pairs.to_csv(args.pairs_out, index=False)
    table = summary(pairs)
    with pd.option_context("display.max_rows", 500, "display.width", 160):
        for space in ("gamma", "linear"):
            wide = table.loc[space].unstack("transition")
            print(f"\n== {space} space: mean PSNR (dB) against the noisy capture ==")
            print(wide["psnr"].reindex(VARIANTS).to_string())
            print(f"\n== {space} space: mean SSIM ==")
            print(wide["ssim"].reindex(VARIANTS).to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
