"""CLID losses: L_total = λ_rec L_rec + λ_amb L_amb + λ_aux (λ_zero L_zero + λ_cons L_cons).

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
    }
    a2, s2 = a.view(b, n_views, *a.shape[1:]), s.view(b, n_views, *s.shape[1:])
    flash = s2 * colour.view(1, 1, 3, 1, 1)
    terms["cons"] = (image_distance(a2[:, 0], a2[:, 1], lin, gam, clip_aware=False)
                     + image_distance(flash[:, 0], flash[:, 1], lin, gam, clip_aware=False))
    if weights["zero"] > 0 and weights["aux"] > 0:
        # Flash off: fed the k=0 image at k=0, the model must return it as A (the image
        # reduces to A). S_F is left free there: it has no effect on any image at k=0, and
        # penalising it would only push gradients through the ratio head's 1/k.
        a0, _ = model(ambient, torch.zeros(b, dtype=ambient.dtype, device=ambient.device))
        terms["zero"] = image_distance(a0, ambient, lin, gam)
    else:
        terms["zero"] = a.new_zeros(())
    terms["total"] = (weights["rec"] * terms["rec"] + weights["amb"] * terms["amb"]
                      + weights["aux"] * (weights["zero"] * terms["zero"]
                                          + weights["cons"] * terms["cons"]))
    return terms
