"""Relighting fidelity (the paper's Table I), the sequence check, and the Fig. 2 style figure.

Metric space: PSNR and SSIM compare images gamma-encoded to [0, 1] (``clip(x)^(1/2.2)``,
the response of ``lightning_pipe.imaging``), RGB, ``data_range = 1``: that is the space every
consumer of relit images sees, and it weighs shadows as much as lit areas. ΔLum compares
mean *linear* luminance (``imaging.mean_intensity``), i.e. how much light the relit image
claims: |mean(pred) − mean(target)| / mean(target) in %.

Methods per transition: CLID; ``naive`` — the input scaled by the level ratio (target 0
gives the zero image, since the ratio is 0); ``ground truth`` — the simulator's exact
A + k·S (clipped), the ceiling set by sensor noise; and the ground truth projected onto
CLID's one-channel S_F ⊗ C_F, the ceiling of the decomposition format itself (the last two
only where GT rows exist).
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from skimage.metrics import peak_signal_noise_ratio, structural_similarity
from tqdm import tqdm

from lightning_pipe.clid.data import SceneSet
from lightning_pipe.imaging import GAMMA, LUMA, linear_to_gray8, linear_to_rgb8, mean_intensity
from lightning_pipe.relight import relight

log = logging.getLogger(__name__)

# (input level, target level, predicted image) -> prediction; one per method.
Predictor = Callable[[str, float, float], np.ndarray | None]


def display(linear: np.ndarray) -> np.ndarray:
    """Linear -> gamma-encoded [0, 1] float (the metric space)."""
    return np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0) ** GAMMA


PSNR_CAP_DB = 60.0  # identical images (e.g. both fully saturated) would give infinity


def pair_metrics(pred: np.ndarray, target: np.ndarray) -> dict[str, float]:
    """PSNR (dB, capped at 60), SSIM and ΔLum (%) of one predicted linear image vs. its target."""
    p, t = display(pred), display(target)
    mse = float(np.mean((p - t) ** 2))
    psnr = PSNR_CAP_DB if mse <= 10 ** (-PSNR_CAP_DB / 10) else float(
        peak_signal_noise_ratio(t, p, data_range=1.0))
    win = min(7, *(s if s % 2 else s - 1 for s in t.shape[:2]))
    ssim = float(structural_similarity(t, p, data_range=1.0, channel_axis=-1, win_size=win))
    lum_t, lum_p = mean_intensity(target), mean_intensity(pred)
    dlum = abs(lum_p - lum_t) / lum_t * 100.0 if lum_t > 0 else float("nan")
    return {"psnr": psnr, "ssim": ssim, "dlum": dlum}


def transition_name(k_in: float, k_out: float) -> str:
    return f"{round(k_in * 100)}→{round(k_out * 100)}"


def naive_relight(image: np.ndarray, k_in: float, k_out: float) -> np.ndarray:
    """No decomposition: scale the capture by k_out / k_in (the zero image for k_out = 0)."""
    return np.clip(np.asarray(image, dtype=np.float32) * (k_out / k_in), 0.0, 1.0)


def fidelity_pairs(scenes: SceneSet, transitions: Sequence[tuple[float, float]],
                   methods: Mapping[str, Predictor]) -> pd.DataFrame:
    """One row per (method, scene, transition) with PSNR, SSIM, ΔLum."""
    rows = []
    for scene in tqdm(scenes.names, desc="clid eval", unit="scene", leave=False):
        for k_in, k_out in transitions:
            try:
                target = scenes.capture(scene, k_out)
            except KeyError:
                log.warning("scene %s has no capture at %.2f; transition skipped", scene, k_out)
                continue
            for method, predict in methods.items():
                pred = predict(scene, k_in, k_out)
                if pred is None:
                    continue
                rows.append({"method": method, "scene": scene,
                             "transition": transition_name(k_in, k_out),
                             **pair_metrics(pred, target)})
    return pd.DataFrame(rows)


def summarise_fidelity(pairs: pd.DataFrame, transitions: Sequence[tuple[float, float]]
                       ) -> pd.DataFrame:
    """Table I: per method, 'All' then each transition, mean and std of every metric."""
    order = ["All"] + [transition_name(a, b) for a, b in transitions]
    rows = []
    for method in dict.fromkeys(pairs["method"]):
        sub = pairs[pairs["method"] == method]
        for name in order:
            part = sub if name == "All" else sub[sub["transition"] == name]
            if part.empty:
                continue
            row: dict[str, Any] = {"method": method, "transition": name, "pairs": len(part)}
            for metric, label in (("psnr", "psnr_db"), ("ssim", "ssim"), ("dlum", "dlum_pct")):
                values = part[metric].to_numpy(dtype=float)
                row[label] = float(np.nanmean(values)) if np.isfinite(values).any() else np.nan
                row[f"{label}_std"] = float(np.nanstd(values)) if np.isfinite(values).any() else np.nan
            rows.append(row)
    return pd.DataFrame(rows)


def static_predictors(scenes: SceneSet, decompose_fn: Callable[[np.ndarray, np.ndarray],
                                                                tuple[np.ndarray, np.ndarray]],
                      colour: np.ndarray, input_levels: Sequence[float]
                      ) -> dict[str, Predictor]:
    """CLID / naive / ground-truth predictors for held-out static scenes.

    CLID decomposes each (scene, input level) once (cached for the scene being evaluated).
    """
    cache: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}

    def clid(scene: str, k_in: float, k_out: float) -> np.ndarray:
        key = (scene, k_in)
        if key not in cache:
            if cache and next(iter(cache))[0] != scene:
                cache.clear()  # scenes are evaluated one after another: keep one
            levels = [k for k in input_levels if k > 0]
            images = np.stack([scenes.capture(scene, k) for k in levels])
            ambient, light = decompose_fn(images, np.asarray(levels, dtype=np.float32))
            for i, k in enumerate(levels):
                cache[(scene, k)] = (ambient[i], light[i])
        ambient, light = cache[key]
        return relight(ambient, light, colour, k_out)

    def naive(scene: str, k_in: float, k_out: float) -> np.ndarray:
        return naive_relight(scenes.capture(scene, k_in), k_in, k_out)

    def ground_truth(scene: str, k_in: float, k_out: float) -> np.ndarray | None:
        if scene not in scenes.ambient_gt or scene not in scenes.light_gt:
            return None
        # The simulator's S is RGB (per unit k), so the colour is already in it.
        return relight(scenes.ambient_gt[scene], scenes.light_gt[scene], np.ones(3), k_out)

    def one_channel(scene: str, k_in: float, k_out: float) -> np.ndarray | None:
        if scene not in scenes.ambient_gt or scene not in scenes.light_gt:
            return None
        light, colour_gt = project_light(scenes.light_gt[scene])
        return relight(scenes.ambient_gt[scene], light, colour_gt, k_out)

    methods: dict[str, Predictor] = {"CLID": clid, "naive (level ratio)": naive}
    if scenes.ambient_gt:
        methods["ground truth A + k·S"] = ground_truth
        methods["ground truth, one-channel S_F (format ceiling)"] = one_channel
    return methods


def project_light(light_rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best one-channel S_F (H, W, 1) and colour C_F (mean 1) for an RGB light image.

    CLID's S_F ⊗ C_F cannot hold the albedo colour of the light's contribution; the
    least-squares projection of the true S onto one global colour shows what the format
    itself costs (the CLID ceiling), separately from what the network gets wrong.
    """
    light_rgb = np.asarray(light_rgb, dtype=np.float64)
    total = light_rgb.reshape(-1, 3).sum(axis=0)
    colour = 3.0 * total / total.sum() if total.sum() > 0 else np.ones(3)
    s = (light_rgb @ colour) / float(colour @ colour)
    return s[..., None].astype(np.float32), colour.astype(np.float32)


# ---------------------------------------------------------------------------------------
# Sequence check: relit capture frames vs. the 0 % / 100 % reference recordings.

def orb_keypoints(gray8: np.ndarray, features: int) -> int:
    import cv2

    orb = cv2.ORB_create(nfeatures=features)
    return len(orb.detect(gray8, None))


def _frame_stats(images: np.ndarray, features: int) -> tuple[list[int], list[float]]:
    counts = [orb_keypoints(linear_to_gray8(img), features) for img in images]
    return counts, [mean_intensity(img) for img in images]


def reference_stats(frames_path: str | Path, features: int, batch_size: int) -> dict[str, float]:
    """Mean ORB keypoint count and mean intensity over a reference recording."""
    from lightning_pipe.frames import FrameTable

    table = FrameTable(frames_path)
    counts: list[int] = []
    means: list[float] = []
    for _, images in table.iter_images(batch_size):
        c, m = _frame_stats(images, features)
        counts += c
        means += m
    return {"keypoints": float(np.mean(counts)) if counts else np.nan,
            "intensity": float(np.mean(means)) if means else np.nan, "frames": len(counts)}


def relit_stats(components: Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                colour: np.ndarray, targets: Sequence[float], features: int
                ) -> dict[str, dict[float, dict[str, float]]]:
    """Means over a sequence of relit frames: {"CLID"|"naive": {level: {keypoints, intensity}}}.

    ``components`` yields (images, levels, ambient, light) batches of the capture run.
    """
    acc: dict[str, dict[float, list[list[float]]]] = defaultdict(lambda: defaultdict(lambda: [[], []]))
    for images, levels, ambient, light in components:
        for k in targets:
            for method, pred in (
                ("CLID", relight(ambient, light, colour, k)),
                ("naive", np.stack([naive_relight(img, float(lv), k)
                                    for img, lv in zip(images, levels, strict=True)])),
            ):
                c, m = _frame_stats(pred, features)
                acc[method][k][0] += c
                acc[method][k][1] += m
    return {method: {k: {"keypoints": float(np.mean(v[0])), "intensity": float(np.mean(v[1]))}
                     for k, v in by_level.items()} for method, by_level in acc.items()}


def sequence_rows(name: str, relit: Mapping[str, Mapping[float, Mapping[str, float]]],
                  refs: Mapping[float, Mapping[str, float]]) -> list[dict[str, Any]]:
    rows = []
    for method, by_level in relit.items():
        for k, ref in refs.items():
            got = by_level[k]
            rows.append({
                "sequence": name, "reference": f"{round(k * 100)} %", "method": method,
                "keypoints_relit": got["keypoints"], "keypoints_ref": ref["keypoints"],
                "keypoints_change_pct": _pct(got["keypoints"], ref["keypoints"]),
                "intensity_relit": got["intensity"], "intensity_ref": ref["intensity"],
                "intensity_change_pct": _pct(got["intensity"], ref["intensity"]),
            })
    return rows


def _pct(value: float, reference: float) -> float:
    return 100.0 * (value - reference) / reference if reference else float("nan")


def with_means(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Append one 'mean' row per (method, reference) over sequences (the paper's summary)."""
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    means = (df.groupby(["method", "reference"], sort=False)
             .mean(numeric_only=True).reset_index())
    means.insert(0, "sequence", "mean")
    return pd.concat([df, means[df.columns]], ignore_index=True)


# ---------------------------------------------------------------------------------------
# Figure: one frame relit 0 %..100 % plus A and S_F.

def relighting_figure(path: str | Path, image: np.ndarray, level: float, ambient: np.ndarray,
                      light: np.ndarray, colour: np.ndarray, steps: int, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lightning_pipe.atomic import atomic_path

    levels = np.linspace(0.0, 1.0, steps)
    relit = relight(ambient, light, colour, levels)
    panels = [(f"input ({round(level * 100)} %)", linear_to_rgb8(image), None),
              ("ambient A", linear_to_rgb8(ambient), None),
              ("light map S_F", light @ LUMA if light.shape[-1] == 3 else light[..., 0],
               "inferno")]
    panels += [(f"{round(k * 100)} %", linear_to_rgb8(img), None)
               for k, img in zip(levels, relit, strict=True)]
    cols = 7
    rows = -(-len(panels) // cols)
    h, w = image.shape[:2]
    fig, axes = plt.subplots(rows, cols, figsize=(cols * 2.2, rows * (2.2 * h / w + 0.35) + 0.4),
                             squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (label, data, cmap) in zip(axes.flat, panels, strict=False):
        ax.imshow(data, cmap=cmap)
        ax.set_title(label, fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
