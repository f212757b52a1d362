"""CLID training: pre-training on MIT pairs, fine-tuning on static scenes.

One loop serves both stages; they differ in data (mixed MIT pairs vs. real captures) and
in the loss weights (λ_zero = 0 in pre-training, > 0 in fine-tuning). Fine-tuning holds out
a seeded fraction of the static scenes by name; the split goes into the checkpoint and the
log so the evaluation uses exactly the scenes training never saw.
"""

from __future__ import annotations

import csv
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from lightning_pipe.atomic import atomic_path
from lightning_pipe.clid.checkpoint import load_model, save_checkpoint
from lightning_pipe.clid.config import model_config
from lightning_pipe.clid.data import BatchSampler, load_mit_pairs, load_static, split_scenes
from lightning_pipe.clid.losses import clid_losses
from lightning_pipe.clid.model import CLIDNet
from lightning_pipe.digest import file_sha256
from lightning_pipe.errors import ConfigError, InputError

log = logging.getLogger(__name__)

LOG_COLUMNS = ("stage", "step", "lr", "total", "rec", "amb", "amb_log", "zero", "cons", "elapsed_s",
               "heldout_psnr", "heldout_ssim", "heldout_psnr_clean", "heldout_ssim_clean")
# A learning-curve probe: the model (in eval mode) -> held-out metrics for the log.
Monitor = Callable[[CLIDNet], Mapping[str, float]]


def resolve_device(name: str) -> torch.device:
    """``cuda`` only if asked for and present; otherwise the CPU (with a warning)."""
    if name.startswith("cuda"):
        if torch.cuda.is_available():
            return torch.device(name)
        log.warning("device '%s' requested but CUDA is not available; using the CPU", name)
    return torch.device("cpu")


def _lr_at(step: int, steps: int, lr: float) -> float:
    """Short linear warm-up, then cosine decay to 5 % of the peak."""
    warmup = max(1, min(20, steps // 10))
    if step < warmup:
        return lr * (step + 1) / warmup
    progress = (step - warmup) / max(1, steps - warmup)
    return lr * (0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * progress)))


def fit(model: CLIDNet, sampler: BatchSampler, steps: int, lr: float,
        weights: Mapping[str, float], loss_cfg: Mapping[str, float], device: torch.device,
        stage: str, monitor: Monitor | None = None, every: int = 0) -> list[dict[str, Any]]:
    """Train ``model`` in place for ``steps`` steps; returns one log row per step.

    ``monitor`` (every ``every`` steps and after the last) adds held-out metrics to the
    row: the learning curve that says what more steps buy. Its time is not in elapsed_s.
    """
    model.to(device).train()
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    for step in tqdm(range(steps), desc=f"clid {stage}", unit="step", leave=False):
        current = _lr_at(step, steps, lr)
        for group in optimiser.param_groups:
            group["lr"] = current
        batch = sampler.sample()
        t = {name: torch.from_numpy(getattr(batch, name)).to(device)
             for name in ("inputs", "input_levels", "targets", "target_levels", "ambient")}
        terms = clid_losses(model, t["inputs"], t["input_levels"], t["targets"],
                            t["target_levels"], t["ambient"], weights, loss_cfg)
        optimiser.zero_grad(set_to_none=True)
        terms["total"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimiser.step()
        row = {"stage": stage, "step": step, "lr": current,
               **{k: float(v.detach()) for k, v in terms.items()},
               "elapsed_s": time.perf_counter() - started}
        if not math.isfinite(row["total"]):
            raise FloatingPointError(f"{stage}: loss became {row['total']} at step {step}")
        if monitor is not None and every > 0 and ((step + 1) % every == 0 or step == steps - 1):
            probe_started = time.perf_counter()
            model.eval()
            row.update(monitor(model))
            model.train()
            started += time.perf_counter() - probe_started
            log.info("%s step %d: held-out PSNR %.2f dB, SSIM %.3f (noise-free target: %.2f / "
                     "%.3f)", stage, step + 1, row["heldout_psnr"], row["heldout_ssim"],
                     row["heldout_psnr_clean"], row["heldout_ssim_clean"])
        rows.append(row)
        if step % 50 == 0 or step == steps - 1:
            log.info("%s step %d/%d loss %.4f (rec %.4f amb %.4f)", stage, step + 1, steps,
                     row["total"], row["rec"], row["amb"])
    model.eval()
    return rows


def heldout_monitor(scenes: Any, transitions: Sequence[Sequence[float]],
                    device: torch.device) -> Monitor:
    """Mean CLID PSNR/SSIM over ``scenes`` and ``transitions``, against the capture and the
    noise-free target, with Table I's metrics but the raw network: no Lee filter and no ρ
    calibration (fitted after training), so its last point is not Table I's number."""
    from lightning_pipe.clid import evaluate as ev
    from lightning_pipe.clid.infer import decompose
    from lightning_pipe.levels import level_key

    levels = sorted({level_key(k) for lv in scenes.levels for k in lv})
    usable = [(a, b) for a, b in transitions if level_key(a) in levels and level_key(b) in levels]

    def probe(model: CLIDNet) -> dict[str, float]:
        def decompose_fn(images: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return decompose(model, images, k, device)

        colour = model.light_colour.detach().cpu().numpy()
        methods = {"CLID": ev.static_predictors(scenes, decompose_fn, colour, levels)["CLID"]}
        pairs = ev.fidelity_pairs(scenes, usable, methods)
        out = {"heldout_psnr": float(pairs["psnr"].mean()), "heldout_ssim": float(pairs["ssim"].mean())}
        for name in ("psnr", "ssim"):
            col = f"{name}_clean"
            out[f"heldout_{col}"] = float(pairs[col].mean()) if col in pairs else float("nan")
        return out

    return probe


def fit_rho_calibration(model: CLIDNet, scenes: Any, device: torch.device,
                        levels: Sequence[float] = (0.25, 0.5, 1.0)) -> dict[str, float]:
    """Fit the image-level ρ calibration (clid/calibrate.py) on scenes with ground truth."""
    from lightning_pipe.clid.calibrate import fit_calibration, image_log_rho
    from lightning_pipe.clid.infer import decompose

    model.rho_calibration = None
    colour = model.light_colour.detach().cpu().numpy()
    predicted, true = [], []
    for scene in scenes.names:
        if scene not in scenes.ambient_gt or scene not in scenes.light_gt:
            continue
        usable = [k for k in levels if np.isclose(scenes.levels[scenes.names.index(scene)], k).any()]
        if not usable:
            continue
        images = np.stack([scenes.capture(scene, k) for k in usable])
        ambient, light = decompose(model, images, np.asarray(usable, np.float32), device)
        for i in range(len(usable)):
            predicted.append(image_log_rho(ambient[i], light[i], colour, images[i]))
            true.append(image_log_rho(scenes.ambient_gt[scene], scenes.light_gt[scene],
                                      np.ones(3), images[i]))
    return fit_calibration(predicted, true)


def write_log_csv(path: str | Path, rows: list[dict[str, Any]]) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=LOG_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


def train_stage(stage: str, data_path: str | Path, out_path: str | Path, log_csv: str | Path,
                cfg: Mapping[str, Any], init: str | Path | None = None) -> dict[str, Any]:
    """Run one training stage from files to files; returns the checkpoint's extra fields.

    ``stage`` is ``pretrain`` (data = MIT pairs table) or ``finetune`` (data = static table).
    Inputs are read and checked before training starts; the checkpoint and the log appear
    only when training finished.
    """
    if stage not in ("pretrain", "finetune"):
        raise ValueError(f"unknown stage {stage}")
    st = cfg[stage]
    arch = model_config(cfg)
    device = resolve_device(cfg["device"])
    seed = int(cfg["seed"])
    data_path = Path(data_path)
    split: dict[str, Any] | None = None
    if stage == "pretrain":
        scenes = load_mit_pairs(data_path)
    else:
        scenes = load_static(data_path)
        if len(scenes.names) < 2:
            raise InputError(data_path, "fine-tuning needs at least two static scenes "
                                        "(one is held out)")
        try:
            train_names, heldout = split_scenes(scenes.names, st["heldout_fraction"],
                                                st["split_seed"])
        except ValueError as exc:
            raise InputError(data_path, str(exc)) from exc
        split = {"seed": st["split_seed"], "fraction": st["heldout_fraction"],
                 "train": train_names, "heldout": heldout}
        heldout_set = scenes.subset(heldout[:st["curve_scenes"]])
        scenes = scenes.subset(train_names)
        log.info("fine-tuning on %d scenes, holding out %d: %s", len(train_names), len(heldout),
                 ", ".join(heldout))
    lineage: list[dict[str, Any]] = []
    torch.manual_seed(seed)
    if init is not None:
        model, init_meta = load_model(init, expected=arch)
        lineage = list(init_meta.get("lineage", []))
        init_info: dict[str, Any] | None = {"path": str(init), "sha256": file_sha256(init)}
    else:
        model = CLIDNet(arch)
        init_info = None
        if stage == "finetune":
            log.warning("fine-tuning without --init: training from random weights")
    try:
        sampler = BatchSampler(scenes, st["crop"], st["batch_size"], seed=seed + 1,
                               # (pre-training's mixing only: fine-tuning's stills are
                               # captures, its block has no such keys)
                               **{k: st[k] for k in ("targets", "sensor_noise") if k in st},
                               ambient_gain=st["ambient_gain"], light_gain=st["light_gain"])
    except ValueError as exc:
        raise InputError(data_path, str(exc)) from exc
    if stage == "pretrain" and st["weights"]["zero"] > 0:
        log.warning("pre-training with λ_zero = %g (the paper uses 0)", st["weights"]["zero"])
    monitor = None
    if stage == "finetune" and st["curve_every"] > 0:  # (pretrain has no held-out set)
        monitor = heldout_monitor(heldout_set, cfg["eval"]["transitions"], device)
    started = time.perf_counter()
    try:
        rows = fit(model, sampler, st["steps"], st["lr"], st["weights"], cfg["loss"], device, stage,
                   monitor, st["curve_every"] if monitor is not None else 0)
    except FloatingPointError as exc:
        raise ConfigError(f"clid.{stage}.lr", f"training diverged ({exc}); lower the learning rate") from exc
    wall = time.perf_counter() - started
    info = {"stage": stage, "steps": st["steps"], "wall_s": round(wall, 2),
            "data": {"path": str(data_path), "sha256": file_sha256(data_path)},
            "init": init_info, "seed": seed, "params": dict(st),
            "final_loss": rows[-1]["total"] if rows else None}
    extra: dict[str, Any] = {"stage": stage, "lineage": [*lineage, info],
                             "loss": dict(cfg["loss"]),
                             "image_size": [int(v) for v in scenes.images[0].shape[1:3]]}
    if split is not None:
        extra["split"] = split
    elif init is not None and "split" in init_meta:
        extra["split"] = init_meta["split"]
    model.cpu()
    if stage == "finetune" and st["calibrate"]:
        extra["rho_calibration"] = fit_rho_calibration(model, scenes, torch.device("cpu"))
        log.info("ρ calibration on %d training scenes: log ρ̄' = %.3f·log ρ̄ + %.3f (r %.2f)",
                 extra["rho_calibration"]["scenes"], extra["rho_calibration"]["a"],
                 extra["rho_calibration"]["b"], extra["rho_calibration"].get("r", float("nan")))
    save_checkpoint(out_path, model, extra)
    write_log_csv(log_csv, rows)
    log.info("%s: %d steps in %.1f s, final loss %.4f, light colour %s", stage, st["steps"], wall,
             info["final_loss"] or float("nan"), np.round(model.light_colour.detach().numpy(), 3))
    return extra

