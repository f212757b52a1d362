"""CLID's learning curve: what its training time buys, read from the two training logs.

``clid-train`` logs one row per step (``results/clid/{pretrain,finetune}_log.csv``), and the
fine-tuning stage probes its held-out stills every ``clid.finetune.curve_every`` steps. This
module turns the two logs into one table and one figure on a common axis (steps and seconds
since pre-training began), so a reader sees how much held-out PSNR the last stretch of
training bought and what it cost. Pure maths apart from :func:`write_learning_curve`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from lightning_pipe.errors import InputError

REQUIRED_COLUMNS = ("stage", "step", "total", "elapsed_s")
logger = logging.getLogger(__name__)

HELDOUT_COLUMNS = ("heldout_psnr", "heldout_ssim", "heldout_psnr_clean", "heldout_ssim_clean")


def read_training_log(path: str | Path, stage: str) -> pd.DataFrame:
    """One ``clid-train`` log, checked: its columns, its stage, finite steps and times."""
    path = Path(path)
    try:
        log = pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise InputError(path, f"not a readable training log ({exc})") from exc
    missing = [c for c in (*REQUIRED_COLUMNS, *HELDOUT_COLUMNS) if c not in log.columns]
    if missing:
        raise InputError(path, f"training log lacks column(s) {', '.join(missing)}")
    if log.empty:
        raise InputError(path, "training log has no steps")
    stages = set(log["stage"].astype(str))
    if stages != {stage}:
        raise InputError(path, f"expected a {stage} log, found stage(s) {', '.join(sorted(stages))}")
    for col in ("step", "total", "elapsed_s"):
        values = pd.to_numeric(log[col], errors="coerce").to_numpy(float)
        if not np.isfinite(values).all():
            raise InputError(path, f"column {col} holds a missing or non-finite value")
    steps = log["step"].to_numpy(int)
    if not (np.diff(steps) > 0).all():
        raise InputError(path, "steps are not strictly increasing")
    return log


def step_count(log: pd.DataFrame) -> int:
    """Steps a stage ran: its last step index plus one (steps start at 0)."""
    return int(log["step"].iloc[-1]) + 1


def learning_curve(pretrain: pd.DataFrame, finetune: pd.DataFrame) -> pd.DataFrame:
    """The held-out probes of fine-tuning on the whole training's step and time axis.

    Pre-training has no held-out set (its MIT pairs are all training data), so the curve's
    points are the fine-tuning probes; ``total_steps`` and ``training_s`` count the
    pre-training's steps and seconds too, since both are what a better model costs.
    ``gain_db`` is each probe's PSNR minus the previous probe's (NaN for the first).
    """
    pre_steps = step_count(pretrain)
    pre_seconds = float(pretrain["elapsed_s"].iloc[-1])
    probes = finetune.dropna(subset=["heldout_psnr"])
    curve = pd.DataFrame({
        "finetune_step": probes["step"].to_numpy(int) + 1,
        "total_steps": pre_steps + probes["step"].to_numpy(int) + 1,
        "training_s": pre_seconds + probes["elapsed_s"].to_numpy(float),
        **{col.removeprefix("heldout_"): probes[col].to_numpy(float) for col in HELDOUT_COLUMNS},
    })
    curve["gain_db"] = curve["psnr"].diff()
    return curve.reset_index(drop=True)


def smoothed_loss(log: pd.DataFrame, window: int = 50) -> np.ndarray:
    """The per-step training loss as a trailing mean over ``window`` steps (batches of a
    few crops are noisy; the trend is what the figure shows)."""
    total = log["total"].to_numpy(float)
    return pd.Series(total).rolling(window, min_periods=1).mean().to_numpy()


def curve_caption(curve: pd.DataFrame, pretrain: pd.DataFrame, finetune: pd.DataFrame) -> str:
    pre_s = float(pretrain["elapsed_s"].iloc[-1])
    fine_s = float(finetune["elapsed_s"].iloc[-1])
    text = (f"CLID's learning curve: held-out PSNR/SSIM of the fine-tuning probes (against the "
            f"noisy capture and, *_clean, the noise-free target) over the whole training; "
            f"pre-training {step_count(pretrain)} steps in {pre_s:.0f} s, fine-tuning "
            f"{step_count(finetune)} steps in {fine_s:.0f} s")
    halfway = curve[curve["finetune_step"] <= curve["finetune_step"].iloc[-1] / 2]
    if not halfway.empty:
        first, last = halfway.iloc[-1], curve.iloc[-1]
        text += (f"; fine-tuning's second half (steps {int(first['finetune_step'])}–"
                 f"{int(last['finetune_step'])}) moved held-out PSNR by "
                 f"{last['psnr'] - first['psnr']:+.2f} dB")
    return text


def write_learning_curve(pretrain_csv: str | Path, finetune_csv: str | Path,
                         out_stem: str | Path, figure: str | Path) -> pd.DataFrame:
    """Read both logs, write ``out_stem``.{csv,md,tex} and the PNG ``figure``."""
    from lightning_pipe.tables import write_table

    pretrain = read_training_log(pretrain_csv, "pretrain")
    finetune = read_training_log(finetune_csv, "finetune")
    curve = learning_curve(pretrain, finetune)
    if curve.empty:
        raise InputError(finetune_csv, "no held-out probe in the fine-tuning log "
                                       "(clid.finetune.curve_every is 0)")
    _plot(curve, pretrain, finetune, figure)
    written = write_table(curve, out_stem, caption=curve_caption(curve, pretrain, finetune))
    last = curve.iloc[-1]
    logger.info("learning curve: %d probes, held-out PSNR %.2f dB / SSIM %.3f after %d steps "
             "(%.0f s of training); wrote %s and %s", len(curve), last["psnr"], last["ssim"],
             int(last["total_steps"]), last["training_s"], ", ".join(map(str, written)), figure)
    return curve


def _plot(curve: pd.DataFrame, pretrain: pd.DataFrame, finetune: pd.DataFrame,
          figure: str | Path) -> None:
    import matplotlib

    from lightning_pipe.atomic import atomic_path

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pre_steps = step_count(pretrain)
    fig, (loss_ax, psnr_ax) = plt.subplots(1, 2, figsize=(9, 3.4), dpi=120)
    loss_ax.plot(pretrain["step"] + 1, smoothed_loss(pretrain), label="pre-training (MIT pairs)")
    loss_ax.plot(pre_steps + finetune["step"] + 1, smoothed_loss(finetune),
                 label="fine-tuning (stills)")
    loss_ax.set_xlabel("training step")
    loss_ax.set_ylabel("loss (trailing mean, 50 steps)")
    loss_ax.legend(fontsize=8)
    psnr_ax.plot(curve["total_steps"], curve["psnr"], "o-", label="vs noisy capture")
    psnr_ax.plot(curve["total_steps"], curve["psnr_clean"], "s--", label="vs noise-free target")
    psnr_ax.axvline(pre_steps, color="0.7", lw=0.8)
    psnr_ax.set_xlabel("training step (pre-training + fine-tuning)")
    psnr_ax.set_ylabel("held-out PSNR (dB)")
    psnr_ax.legend(fontsize=8)
    minutes = curve["training_s"].iloc[-1] / 60.0
    psnr_ax.set_title(f"{minutes:.1f} min of training in all", fontsize=9)
    fig.tight_layout()
    with atomic_path(figure) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
