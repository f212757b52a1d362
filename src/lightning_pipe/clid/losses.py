"""CLID losses: L_total = λ_rec L_rec + λ_amb L_amb + λ_amb_log L_amb_log
+ λ_aux (λ_zero L_zero + λ_cons L_cons).

Distances are L1 on linear values plus L1 on gamma-encoded values. Linear L1 alone is
dominated by the brightly lit foreground and ignores shadows; every consumer of relit
images (ORB, SLAM, the PSNR/SSIM of the evaluation) sees them through the gamma-2.2
response, where dark regions matter as much as bright ones. The linear term keeps the
physics (additivity) anchored where gamma compresses highlights.

Captures are clipped by the sensor, so a relit prediction is compared *as the sensor would
have recorded it*: where the target is saturated, any prediction >= 1 is right; where it
is not, the unclipped prediction is compared (so a gradient still flows when the model
over-shoots past 1).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
import torch.nn.functional as F

from lightning_pipe.clid.model import CLIDNet, gamma_encode, relight_torch

SATURATED = 0.999  # a target at or above this is taken as clipped by the sensor


def image_distance(pred: torch.Tensor, target: torch.Tensor, linear_weight: float,
                   gamma_weight: float, clip_aware: bool = True) -> torch.Tensor:
    """Mean of linear-L1 and gamma-L1 between a prediction and a (clipped) capture."""
    if clip_aware:
        pred = torch.where(target >= SATURATED, pred.clamp(max=1.0), pred)
    loss = pred.new_zeros(())
    if linear_weight:
        loss = loss + linear_weight * (pred - target).abs().mean()
    if gamma_weight:
        loss = loss + gamma_weight * (gamma_encode(pred) - gamma_encode(target)).abs().mean()
    return loss


LOG_EPS = 2e-3   # linear floor of the log-ambient term (about the sensor's noise in the dark)
LOG_POOL = 4     # the log-ambient term compares 4x4 means: the k = 0 capture is noisy


def log_distance(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean |log(pred + eps) − log(target + eps)| of pooled images (scale-invariant).

    The ratio heads predict A as a share of the capture; under L1 (linear or gamma) the
    gradient of an under-estimated share shrinks with the predicted A itself, so a model
    that predicts too little ambient in bright-ambient scenes is hardly pulled back, and
    dark scenes drive every scene's share down (measured: a constant ~3 % share for all
    scenes). In log space a factor of two costs the same whether A is bright or dark.
    """
    pool = LOG_POOL if min(pred.shape[-2:]) >= LOG_POOL else 1
    valid = (F.max_pool2d(target, pool) < SATURATED).to(pred.dtype)  # no clipped pixel inside
    pred, target = F.avg_pool2d(pred, pool), F.avg_pool2d(target, pool)
    diff = (torch.log(pred.clamp(min=0.0) + LOG_EPS) - torch.log(target.clamp(min=0.0) + LOG_EPS)).abs()
    return (diff * valid).sum() / valid.sum().clamp(min=1.0)


def clid_losses(model: CLIDNet, inputs: torch.Tensor, input_levels: torch.Tensor,
                targets: torch.Tensor, target_levels: torch.Tensor, ambient: torch.Tensor,
                weights: Mapping[str, float], loss_cfg: Mapping[str, float]
                ) -> dict[str, torch.Tensor]:
    """All loss terms for a batch; ``total`` is the one to minimise.

    inputs (B, 2, 3, h, w) at input_levels (B, 2): two views of each scene at different
    levels; targets (B, T, 3, h, w) at target_levels (B, T); ambient (B, 3, h, w) the k=0 image.
    """
    lin, gam = float(loss_cfg["linear"]), float(loss_cfg["gamma"])
    b, n_views = inputs.shape[:2]
    x = inputs.flatten(0, 1)
    k_in = input_levels.flatten()
    a, s = model(x, k_in)
    colour = model.light_colour
    k_t = target_levels.repeat_interleave(n_views, dim=0)
    relit = relight_torch(a, s, colour, k_t)
    y = targets.repeat_interleave(n_views, dim=0)
    amb = ambient.repeat_interleave(n_views, dim=0)
    terms = {
        "rec": image_distance(relit, y, lin, gam),
        "amb": image_distance(a, amb, lin, gam),
        "amb_log": log_distance(a, amb) if weights["amb_log"] > 0 else a.new_zeros(()),
    }
    a2, s2 = a.view(b, n_views, *a.shape[1:]), s.view(b, n_views, *s.shape[1:])
    flash = s2 * colour.view(1, 1, 3, 1, 1)
    terms["cons"] = (image_distance(a2[:, 0], a2[:, 1], lin, gam, clip_aware=False)
                     + image_distance(flash[:, 0], flash[:, 1], lin, gam, clip_aware=False))
    if weights["zero"] > 0 and weights["aux"] > 0 and model.config.head != "ambient_ratio":
        # Flash off: fed the k=0 image at k=0, the model must return it as A (the image
        # reduces to A). S_F is left free there: it has no effect on any image at k=0, and
        # penalising it would only push gradients through the ratio head's 1/k.
        a0, _ = model(ambient, torch.zeros(b, dtype=ambient.dtype, device=ambient.device))
        terms["zero"] = image_distance(a0, ambient, lin, gam)
    else:  # (the ambient_ratio head returns the k = 0 capture as A by construction)
        terms["zero"] = a.new_zeros(())
    terms["total"] = (weights["rec"] * terms["rec"] + weights["amb"] * terms["amb"]
                      + weights["amb_log"] * terms["amb_log"]
                      + weights["aux"] * (weights["zero"] * terms["zero"]
                                          + weights["cons"] * terms["cons"]))
    return terms
