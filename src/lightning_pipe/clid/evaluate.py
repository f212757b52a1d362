"""Relighting fidelity (the paper's Table I), the sequence check, and the Fig. 2 style figure.

Metric space: PSNR and SSIM compare images gamma-encoded to [0, 1] (``clip(x)^(1/2.2)``,
the response of ``lightning_pipe.imaging``), RGB, ``data_range = 1``: that is the space every
consumer of relit images sees, and it weighs shadows as much as lit areas. ΔLum compares
mean *linear* luminance (``imaging.mean_intensity``), i.e. how much light the relit image
claims: |mean(pred) − mean(target)| / mean(target) in %.

Methods per transition: CLID; ``naive`` — the input scaled by the level ratio (target 0
gives the zero image, since the ratio is 0); ``ground truth`` — the simulator's exact
A + k·S as the sensor records it without noise (mosaic, quantisation, clipping, demosaic),
the ceiling set by sensor noise (the un-demosaiced A + k·S is ~3 dB lower against a capture); and the ground truth projected onto
CLID's one-channel S_F ⊗ C_F, the ceiling of the decomposition format itself (the last two
only where GT rows exist).
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from skimage.metrics import peak_signal_noise_ratio, structural_similarity
from tqdm import tqdm

from lightning_pipe.clid.data import SceneSet
from lightning_pipe.imaging import GAMMA, LUMA, linear_to_gray8, linear_to_rgb8, mean_intensity
from lightning_pipe.levels import level_key
from lightning_pipe.relight import relight
from lightning_pipe.sensor import SensorModel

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


def clean_target(scenes: SceneSet, scene: str, level: float) -> np.ndarray | None:
    """The noise-free image a camera at ``level`` would record: the simulator's A + k·S
    through the same mosaic, quantisation, clipping and demosaic as a capture, without the
    noise (None without GT rows). Not A + k·S itself: the bilinear demosaic softens
    texture, and that difference alone costs ~3 dB against every real capture."""
    if scene not in scenes.ambient_gt or scene not in scenes.light_gt:
        return None
    from lightning_pipe.capture import capture_linear

    radiance = scenes.ambient_gt[scene] + np.float32(level) * scenes.light_gt[scene]
    return capture_linear(radiance, scenes.sensor, None)  # the one capture model, no noise


def fidelity_pairs(scenes: SceneSet, transitions: Sequence[tuple[float, float]],
                   methods: Mapping[str, Predictor]) -> pd.DataFrame:
    """One row per (method, scene, transition) with PSNR, SSIM, ΔLum against the noisy
    capture at the target level (what a camera records: the paper's Table I), and the same
    against the noise-free target (``*_clean``; NaN without ground truth). The noisy
    target caps every method, the exact decomposition included (sensor noise is not
    predictable), most of all at 0 % where the image is dark; the clean target measures
    the relighting itself."""
    rows = []
    for scene in tqdm(scenes.names, desc="clid eval", unit="scene", leave=False):
        for k_in, k_out in transitions:
            try:
                target = scenes.capture(scene, k_out)
            except KeyError:
                log.warning("scene %s has no capture at %.2f; transition skipped", scene, k_out)
                continue
            clean = clean_target(scenes, scene, k_out)
            for method, predict in methods.items():
                pred = predict(scene, k_in, k_out)
                if pred is None:
                    continue
                row = {"method": method, "scene": scene,
                       "transition": transition_name(k_in, k_out), **pair_metrics(pred, target)}
                if clean is not None:
                    row.update({f"{k}_clean": v for k, v in pair_metrics(pred, clean).items()})
                rows.append(row)
    return pd.DataFrame(rows)


# (pairs column, table column): vs the noisy capture (the paper's Table I), then vs the
# noise-free target.
METRIC_LABELS = (("psnr", "psnr_db"), ("ssim", "ssim"), ("dlum", "dlum_pct"),
                 ("psnr_clean", "psnr_db_vs_noise_free"), ("ssim_clean", "ssim_vs_noise_free"),
                 ("dlum_clean", "dlum_pct_vs_noise_free"))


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
            for metric, label in METRIC_LABELS:
                if metric not in part:
                    continue
                values = part[metric].to_numpy(dtype=float)
                row[label] = float(np.nanmean(values)) if np.isfinite(values).any() else np.nan
                row[f"{label}_std"] = float(np.nanstd(values)) if np.isfinite(values).any() else np.nan
            rows.append(row)
    return pd.DataFrame(rows)


# The columns of Table I's model comparison: each configuration's CLID rows side by side.
COMPARISON_COLUMNS = ("pairs", "psnr_db", "psnr_db_std", "ssim", "ssim_std", "dlum_pct",
                      "psnr_db_vs_noise_free", "ssim_vs_noise_free")
REFERENCE_METHODS = ("naive (level ratio)", "ground truth A + k·S")


class ComparisonError(ValueError):
    """A table that cannot stand beside the others in Table I's comparison (``name``: which)."""

    def __init__(self, name: str, problem: str):
        self.name = name
        self.problem = problem
        super().__init__(f"table {name!r}: {problem}")


def compare_models(tables: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """Table I of several CLID configurations scored on the same held-out stills: each
    table's CLID rows under its name (in the given order), then the first table's naive and
    ground-truth rows once, for scale. Refuses tables whose transitions or pair counts
    differ (then they were not scored on the same stills, and a row-by-row reading would
    mislead). ComparisonError naming the table."""
    if not tables:
        raise ValueError("no table to compare")
    rows: list[pd.DataFrame] = []
    first_name, first = next(iter(tables.items()))
    reference: tuple[tuple[str, int], ...] | None = None
    for name, table in tables.items():
        missing = [c for c in ("method", "transition", *COMPARISON_COLUMNS) if c not in table]
        if missing:
            raise ComparisonError(name, f"lacks column(s) {', '.join(missing)}")
        clid = table[table["method"] == "CLID"]
        if clid.empty:
            raise ComparisonError(name, "has no CLID rows")
        counts = tuple(zip(clid["transition"].astype(str), clid["pairs"].astype(int), strict=True))
        if reference is None:
            reference = counts
        elif counts != reference:
            raise ComparisonError(name, f"has transitions and pairs {list(counts)}, "
                                        f"{first_name!r} {list(reference)}: not the same stills")
        rows.append(clid.assign(model=name, method="CLID"))
    refs = first[first["method"].isin(REFERENCE_METHODS)]
    rows.append(refs.assign(model="(reference)"))
    out = pd.concat(rows, ignore_index=True)
    return out[["model", "method", "transition", *COMPARISON_COLUMNS]].reset_index(drop=True)


def static_predictors(scenes: SceneSet, decompose_fn: Callable[[np.ndarray, np.ndarray],
                                                                tuple[np.ndarray, np.ndarray]],
                      colour: np.ndarray, input_levels: Sequence[float]
                      ) -> dict[str, Predictor]:
    """CLID / naive / ground-truth predictors for held-out static scenes.

    CLID decomposes each (scene, input level) once (cached for the scene being evaluated).
    """
    cache: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}

    def clid(scene: str, k_in: float, k_out: float) -> np.ndarray:
        key = (scene, level_key(k_in))   # the levels' float32 and the config's floats
        if key not in cache:
            if cache and next(iter(cache))[0] != scene:
                cache.clear()  # scenes are evaluated one after another: keep one
            levels = [k for k in input_levels if k > 0]
            images = np.stack([scenes.capture(scene, k) for k in levels])
            ambient, light = decompose_fn(images, np.asarray(levels, dtype=np.float32))
            for i, k in enumerate(levels):
                cache[(scene, level_key(k))] = (ambient[i], light[i])
        ambient, light = cache[key]
        return relight(ambient, light, colour, k_out)

    def naive(scene: str, k_in: float, k_out: float) -> np.ndarray:
        return naive_relight(scenes.capture(scene, k_in), k_in, k_out)

    def ground_truth(scene: str, k_in: float, k_out: float) -> np.ndarray | None:
        # The simulator's exact A + k·S as the sensor records it without noise (mosaic,
        # demosaic): the ceiling any relighting of a capture can reach against a capture.
        return clean_target(scenes, scene, k_out)

    def one_channel(scene: str, k_in: float, k_out: float) -> np.ndarray | None:
        # the same camera path as the ground-truth row (mosaic, quantisation, demosaic, no
        # noise), so the two rows differ only by the one-channel format
        if scene not in scenes.ambient_gt or scene not in scenes.light_gt:
            return None
        from lightning_pipe.capture import capture_linear

        light, colour_gt = project_light(scenes.light_gt[scene])
        radiance = relight(scenes.ambient_gt[scene], light, colour_gt, k_out, clip=False)
        return capture_linear(radiance, scenes.sensor, None)

    methods: dict[str, Predictor] = {"CLID": clid, "naive (level ratio)": naive}
    if scenes.ambient_gt:
        methods["ground truth A + k·S"] = ground_truth
        methods["ground truth, one-channel S_F (format ceiling)"] = one_channel
    return methods


CONSISTENCY_LEVELS = (0.25, 0.5, 1.0)
CLIPPED = 0.98  # pixels at or above this in any capture carry no ratio information


def ambient_ratio_map(ambient: np.ndarray, light: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """ρ = A / (S_F·C_F) per pixel and channel (the scene property behind every capture)."""
    flash = np.asarray(light, dtype=np.float64) * np.asarray(colour, dtype=np.float64)
    return np.asarray(ambient, dtype=np.float64) / np.maximum(flash, 1e-6)


def scene_consistency(ambients: Sequence[np.ndarray], lights: Sequence[np.ndarray],
                      colour: np.ndarray, captures: Sequence[np.ndarray],
                      levels: Sequence[float]) -> dict[str, float]:
    """ρ agreement and ambient shares of one scene decomposed from captures at ``levels``.

    ``rho_disagreement``: median over unclipped pixels and channels of the mean pairwise
    |ρ_i − ρ_j| / ((ρ_i + ρ_j)/2) (0 = the same ρ from every capture; at most 2).
    ``share_<pct>``: predicted ambient share of the capture at that level (sum of A's
    luminance over the capture's); ``share_monotone``: 1 if it rises strictly as k falls.
    """
    rhos = [ambient_ratio_map(a, s, colour) for a, s in zip(ambients, lights, strict=True)]
    valid = np.all([np.asarray(c) < CLIPPED for c in captures], axis=0)
    pairs = [(i, j) for i in range(len(rhos)) for j in range(i + 1, len(rhos))]
    rel = np.mean([np.abs(rhos[i] - rhos[j]) / np.maximum((rhos[i] + rhos[j]) / 2, 1e-12)
                   for i, j in pairs], axis=0)
    out = {"rho_disagreement": float(np.median(rel[valid])) if valid.any() else float("nan")}
    shares = []
    for a, c, k in zip(ambients, captures, levels, strict=True):
        total = float(np.sum(np.asarray(c, dtype=np.float64) @ LUMA))
        share = float(np.sum(np.asarray(a, dtype=np.float64) @ LUMA)) / total if total > 0 else np.nan
        out[f"share_{round(k * 100)}"] = share
        shares.append(share)
    order = np.argsort(levels)
    ordered = np.asarray(shares)[order]
    out["share_monotone"] = float(np.all(np.diff(ordered) < 0))
    return out


def consistency_rows(scenes: SceneSet, decompose_fn: Callable[[np.ndarray, np.ndarray],
                                                               tuple[np.ndarray, np.ndarray]],
                     colour: np.ndarray, levels: Sequence[float] = CONSISTENCY_LEVELS
                     ) -> pd.DataFrame:
    """Per held-out scene: CLID's ρ agreement and shares from captures at ``levels``, and
    the ground truth's (true shares, ρ agreement 0 by construction) where GT rows exist."""
    rows = []
    for scene in scenes.names:
        try:
            captures = [scenes.capture(scene, k) for k in levels]
        except KeyError:
            continue
        ambient, light = decompose_fn(np.stack(captures), np.asarray(levels, dtype=np.float32))
        rows.append({"method": "CLID", "scene": scene,
                     **scene_consistency(list(ambient), list(light), colour, captures, levels)})
        if scene in scenes.ambient_gt and scene in scenes.light_gt:
            # the true A over the same captures CLID's shares divide by: a perfect split
            # scores the truth's shares exactly
            a, s = scenes.ambient_gt[scene], scenes.light_gt[scene]
            rows.append({"method": "ground truth A + k·S", "scene": scene,
                         **scene_consistency([a] * len(levels), [s] * len(levels), np.ones(3),
                                             captures, levels)})
    return pd.DataFrame(rows)


def _logit(x: Any) -> np.ndarray:
    p = np.clip(np.asarray(x, dtype=np.float64), 1e-4, 1 - 1e-4)
    return np.log(p / (1 - p))


def summarise_consistency(rows: pd.DataFrame) -> pd.DataFrame:
    """Table I's companion: per method, median ρ disagreement over scenes, the fraction of
    scenes whose predicted share rises as k falls, the mean share at each level, and (for
    CLID) the correlation of its 50 % share with the true one across scenes (logit)."""
    if rows.empty:
        return pd.DataFrame()
    share_cols = [c for c in rows.columns if c.startswith("share_") and c != "share_monotone"]
    out = []
    truth = rows[rows["method"] == "ground truth A + k·S"].set_index("scene")
    for method in dict.fromkeys(rows["method"]):
        sub = rows[rows["method"] == method]
        row: dict[str, Any] = {"method": method, "scenes": len(sub),
                               "rho_disagreement_median": float(sub["rho_disagreement"].median()),
                               "share_monotone_frac": float(sub["share_monotone"].mean())}
        for c in share_cols:
            row[f"{c}_mean"] = float(sub[c].mean())
        if method != "ground truth A + k·S" and "share_50" in sub and not truth.empty:
            common = sub.set_index("scene").join(
                truth[["share_50"]].rename(columns={"share_50": "share_50_true"})).dropna()
            if len(common) > 2:
                row["share_50_logit_corr"] = float(np.corrcoef(
                    _logit(common["share_50"]), _logit(common["share_50_true"]))[0, 1])
                row["share_50_abs_err_median"] = float(
                    np.median(np.abs(common["share_50"] - common["share_50_true"])))
        out.append(row)
    return pd.DataFrame(out)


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


@dataclass(frozen=True)
class SequenceCamera:
    """How the sequence check records relit frames: the one capture model
    (``lightning_pipe.capture``) with the master seed the score caches record with, so that
    its relit 0 % frames are the images the score caches and a relit const000 SLAM run
    judge (SLAM records with ``slam.seed``; both are 0 by default). ``carried_level`` is
    the level whose capture noise the decomposition still carries (None: noise-free, e.g.
    the Lee-filtered split; ``capture.decomposition_capture_level``)."""

    sensor: SensorModel
    seed: int
    carried_level: float | None


def _recorded(camera: SequenceCamera, frames: np.ndarray, level: float, ambient: np.ndarray,
              light: np.ndarray, colour: np.ndarray, naive: np.ndarray, images: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """CLID's and the naive rescale's frames at ``level`` as the left camera records them."""
    from lightning_pipe.capture import capture_linear, capture_rng, relit_capture

    clid, rescaled = [], []
    for i, frame in enumerate(frames):
        rng = capture_rng(camera.seed, int(frame), level)
        clid.append(relit_capture(ambient[i], light[i], colour, level, camera.carried_level,
                                  camera.sensor, rng))
        rng = capture_rng(camera.seed, int(frame), level)
        rescaled.append(capture_linear(naive[i], camera.sensor, rng, source=images[i]))
    return np.stack(clid), np.stack(rescaled)


def relit_stats(components: Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                           np.ndarray]],
                colour: np.ndarray, targets: Sequence[float], features: int,
                camera: SequenceCamera | None = None
                ) -> dict[str, dict[float, dict[str, float]]]:
    """Means over a sequence of relit frames: {method: {level: {keypoints, intensity}}}.

    ``components`` yields (frame_index, images, levels, ambient, light) batches of the
    capture run. Without ``camera``, ``CLID`` and ``naive`` are the relit images themselves.
    With it they are what the camera records at the target level: a real 0 % recording is
    mostly sensor noise in the dark, and no camera gives the smooth relit frame; that frame
    stays beside them as ``CLID noise-free``.
    """
    acc: dict[str, dict[float, list[list[float]]]] = defaultdict(lambda: defaultdict(lambda: [[], []]))
    for frames, images, levels, ambient, light in components:
        for k in targets:
            clid = relight(ambient, light, colour, k)
            naive = np.stack([naive_relight(img, float(lv), k)
                              for img, lv in zip(images, levels, strict=True)])
            preds = {"CLID": clid, "naive": naive}
            if camera is not None:
                rec_clid, rec_naive = _recorded(camera, frames, k, ambient, light, colour,
                                                naive, images)
                preds = {"CLID": rec_clid, "CLID noise-free": clid, "naive": rec_naive}
            for method, pred in preds.items():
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
