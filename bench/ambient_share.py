# SPDX-License-Identifier: GPL-3.0-or-later
"""Analysis: how well CLID's ambient share follows the truth on the sequences' own frames.

The sequence check (``relighting_sequences.*``) says relit 0 % frames are too bright on
some sequences and too dark on others. This asks where that comes from. For every frame of
each sequence's 50 % capture it decomposes the frame as ``relight`` does (calibration and
Lee filter included) and compares the image-level ambient share lum(A) / lum(I) with the
truth, lum(real 0 % recording of the same frame) / lum(I) (the reference recordings walk
the same path with the same poses). It prints per sequence the median and 10th–90th
percentile of both, their logit correlation within the sequence, and how the relit 0 %
frame's mean luminance splits between pixels the capture saturated (where it holds no
information about the share) and the rest, next to the real recording's; then the logit
correlation and slope over all frames.

It also asks whether the sequence's temporal context would help: it prints the lag-1
autocorrelation of the per-frame logit-share error and the relit 0 % luminance with CLID's
share replaced by its running median over W frames (the ambient component rescaled so that
its image-level share is the smoothed one). If the error were erratic from frame to frame,
smoothing would shrink it; if it is systematic for a viewpoint (autocorrelation near 1), no
window fixes it.

And whether the robot's own training sequences would calibrate it (``--calibrate-on``, the
training sequences): a map logit(share') = a·logit(share) + b fitted on those sequences'
frames against their real 0 % recordings, in two forms, least squares in the logit (a median
fit) and the same slope with b set so that the fitted frames' mean relit 0 % luminance
equals the real one (a mean fit: the relit frame's brightness is a mean, and under a
per-frame error of spread σ a median fit is low by about exp(σ²/2)). Each sequence's relit
0 % luminance with each map is printed; on a sequence not fitted, that is out of sample.

Run it in a finished main job's directory (one core, a few minutes); the CLID block of that
job's ``config.yaml`` is used (``--config``):

    .venv/bin/python bench/ambient_share.py --sequences darklab corridor_window \\
        metal_door_entry office_loop tunnel_in
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
import yaml
from scipy.ndimage import median_filter

from lightning_pipe.clid.checkpoint import load_model
from lightning_pipe.clid.config import model_config, parse_params
from lightning_pipe.clid.infer import denoise_setting, iter_decomposed, match_training_resolution
from lightning_pipe.frames import FrameTable
from lightning_pipe.imaging import LUMA

SATURATED = 0.999
SMOOTHING_WINDOWS = (5, 15, 31, 61)  # frames (10 Hz: 0.5-6 s of the path)


def logit(share: np.ndarray) -> np.ndarray:
    p = np.clip(share, 1e-4, 1 - 1e-4)
    return np.log(p / (1 - p))


def smoothed_relit_zero(pred: np.ndarray, total: np.ndarray, window: int) -> float:
    """Mean relit 0 % luminance with the share's logit median-filtered over ``window`` frames."""
    share = 1.0 / (1.0 + np.exp(-median_filter(logit(pred), size=window, mode="nearest")))
    return float(np.mean(share * total))


def fit_share_map(pred: np.ndarray, true: np.ndarray, total: np.ndarray
                  ) -> dict[str, tuple[float, float]]:
    """(a, b) of logit(share') = a·logit(pred) + b: least squares, and mean-matched."""
    x, y = logit(pred), logit(true)
    a, b = np.polyfit(x, y, 1)
    target = float(np.sum(true * total))

    def excess(b_try: float) -> float:
        return float(np.sum(total / (1.0 + np.exp(-(a * x + b_try))))) - target

    lo, hi = b - 10.0, b + 10.0
    for _ in range(80):  # bisection: the relit luminance rises monotonically with b
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) < 0 else (lo, mid)
    return {"median": (float(a), float(b)), "mean": (float(a), 0.5 * (lo + hi))}


def mapped_relit_zero(pred: np.ndarray, total: np.ndarray, ab: tuple[float, float]) -> float:
    share = 1.0 / (1.0 + np.exp(-(ab[0] * logit(pred) + ab[1])))
    return float(np.mean(share * total))


def clid_params(root: Path, config: Path | None) -> dict:
    """The job's CLID block (defaults filled in), or the schema defaults without a config."""
    path = config if config is not None else root / "config.yaml"
    if not path.is_file():
        if config is not None:
            raise SystemExit(f"{path}: no such config")
        return parse_params({})
    raw = yaml.safe_load(path.read_text()) or {}
    return parse_params(raw.get("clid") or {})


def sequence_shares(model, meta, cfg, root: Path, seq: str) -> dict[str, np.ndarray]:
    """Per frame: total, predicted-ambient and real-0 % luminance, each split by saturation."""
    capture = FrameTable(root / f"results/frames/{seq}/capture.parquet")
    reference = FrameTable(root / f"results/frames/{seq}/ref000.parquet")
    if len(capture) != len(reference):
        raise SystemExit(f"{seq}: capture has {len(capture)} frames, ref000 {len(reference)}")
    match_training_resolution(model, meta, capture.height)
    real = (img for _, imgs in reference.iter_images(16) for img in imgs)
    rows = []
    for batch in iter_decomposed(model, capture, 8, torch.device("cpu"), keep_images=True,
                                 denoise=denoise_setting(cfg, capture.metadata, capture.path)):
        for image, ambient in zip(batch["image"], batch["ambient"], strict=True):
            sat = image.max(axis=-1) >= SATURATED
            lum_i, lum_a = image @ LUMA, np.clip(ambient, 0.0, 1.0) @ LUMA
            lum_r = next(real) @ LUMA
            n = sat.size
            rows.append((lum_i.mean(), lum_a.mean(), lum_r.mean(), lum_a[sat].sum() / n,
                         lum_r[sat].sum() / n))
    cols = np.array(rows, dtype=np.float64).T
    return dict(zip(("total", "ambient", "real0", "ambient_sat", "real0_sat"), cols, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."), help="a finished main job")
    parser.add_argument("--sequences", nargs="+", required=True)
    parser.add_argument("--calibrate-on", nargs="*", default=[], metavar="SEQ",
                        help="fit a share map on these (training) sequences' frames")
    parser.add_argument("--config", type=Path,
                        help="the job's config (default: ROOT/config.yaml, else the defaults)")
    args = parser.parse_args()
    cfg = clid_params(args.root, args.config)
    model, meta = load_model(args.root / "results/clid/model.pt", expected=model_config(cfg),
                             device=torch.device("cpu"))
    every_pred, every_true = [], []
    frames: dict[str, dict[str, np.ndarray]] = {}
    for seq in args.sequences:
        f = frames[seq] = sequence_shares(model, meta, cfg, args.root, seq)
        pred, true = f["ambient"] / f["total"], f["real0"] / f["total"]
        every_pred.append(pred)
        every_true.append(true)
        r = np.corrcoef(logit(pred), logit(true))[0, 1]
        print(f"{seq}: share true {np.median(true):.3f} [{np.percentile(true, 10):.3f}, "
              f"{np.percentile(true, 90):.3f}], CLID {np.median(pred):.3f} "
              f"[{np.percentile(pred, 10):.3f}, {np.percentile(pred, 90):.3f}], logit r {r:.2f}; "
              f"relit 0 % luminance {f['ambient'].mean():.4f} (saturated pixels "
              f"{f['ambient_sat'].mean():.4f}) vs real {f['real0'].mean():.4f} "
              f"({f['real0_sat'].mean():.4f})", flush=True)
        error = logit(pred) - logit(true)
        lag1 = np.corrcoef(error[:-1], error[1:])[0, 1]
        real = f["real0"].mean()
        windows = ", ".join(f"W {w}: {smoothed_relit_zero(pred, f['total'], w) / real - 1:+.0%}"
                            for w in SMOOTHING_WINDOWS)
        print(f"  {seq}: logit error {error.mean():+.2f} ± {error.std():.2f}, lag-1 "
              f"autocorrelation {lag1:.2f}; relit 0 % luminance against real: per frame "
              f"{f['ambient'].mean() / real - 1:+.0%}, smoothed {windows}", flush=True)
    pred, true = np.concatenate(every_pred), np.concatenate(every_true)
    slope = np.polyfit(logit(true), logit(pred), 1)[0]
    print(f"all {len(pred)} frames: logit r {np.corrcoef(logit(pred), logit(true))[0, 1]:.2f}, "
          f"slope of CLID's logit share on the truth's {slope:.2f}")
    fitted = [seq for seq in args.calibrate_on if seq in frames]
    if not fitted:
        return
    joined = {k: np.concatenate([frames[s][k] for s in fitted]) for k in ("ambient", "total", "real0")}
    maps = fit_share_map(joined["ambient"] / joined["total"], joined["real0"] / joined["total"],
                         joined["total"])
    print(f"share maps fitted on {fitted}: " + "; ".join(
        f"{name} a {ab[0]:.2f} b {ab[1]:+.2f}" for name, ab in maps.items()))
    for seq, f in frames.items():
        real, pred = f["real0"].mean(), f["ambient"] / f["total"]
        where = "fitted" if seq in fitted else "held out"
        print(f"  {seq} ({where}): relit 0 % luminance against real: per frame "
              f"{f['ambient'].mean() / real - 1:+.0%}, " + ", ".join(
                  f"{name} map {mapped_relit_zero(pred, f['total'], ab) / real - 1:+.0%}"
                  for name, ab in maps.items()), flush=True)


if __name__ == "__main__":
    main()
