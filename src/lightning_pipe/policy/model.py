"""ILC network: CLID encoder -> global pooling -> concat previous level -> MLP -> K logits.

The encoder is CLID's contracting half (``lightning_pipe.clid.model.CLIDEncoder``), fed the
way CLID is fed: gamma-encoded RGB plus the capture level as a 4th plane. For the policy the
capture level *is* the previous command k_{t-Δ} (the frame was taken under it), so the
pretrained features see what they were trained on. Every encoder level is average-pooled
(brightness and texture at all scales) and the bottleneck is also max-pooled (small blown
highlights that an average would wash out); the previous level is appended once more
before the head so the MLP can model "stay / step" directly.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from lightning_pipe.clid.model import CLIDEncoder, network_input, pad_to_multiple


def pooled_width(encoder: CLIDEncoder) -> int:
    """Length of the pooled feature vector of an encoder (all levels avg + bottleneck max)."""
    config = encoder.config
    return sum(config.channels(i) for i in range(config.depth + 1)) + encoder.out_channels


class PolicyHead(nn.Module):
    """MLP from (pooled features, previous level) to logits over the K levels."""

    def __init__(self, in_features: int, num_levels: int, hidden: Sequence[int], dropout: float):
        super().__init__()
        layers: list[nn.Module] = []
        width = in_features + 1
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU(inplace=True), nn.Dropout(dropout)]
            width = h
        layers.append(nn.Linear(width, num_levels))
        self.mlp = nn.Sequential(*layers)
        # Fixed standardisation of the pooled features, set from the training data
        # (per-feature, not per-sample: a per-sample norm would erase overall brightness).
        self.feature_mean: torch.Tensor
        self.feature_scale: torch.Tensor
        self.register_buffer("feature_mean", torch.zeros(in_features))
        self.register_buffer("feature_scale", torch.ones(in_features))

    def set_standardisation(self, features: torch.Tensor) -> None:
        """Centre and scale each feature by its training mean and standard deviation."""
        std = features.std(dim=0, unbiased=False)
        # A feature that never varied in training must not be blown up at test time.
        floor = max(1e-2 * float(std.mean()), 1e-6)
        self.feature_mean.copy_(features.mean(dim=0))
        self.feature_scale.copy_(1.0 / std.clamp(min=floor))

    def forward(self, features: torch.Tensor, previous_level: torch.Tensor) -> torch.Tensor:
        z = (features - self.feature_mean) * self.feature_scale
        return self.mlp(torch.cat([z, previous_level.view(-1, 1)], dim=1))


class IlluminationPolicy(nn.Module):
    """Linear image (B, 3, H, W) in [0, 1] + previous level (B, 1) -> logits (B, K)."""

    def __init__(self, encoder: CLIDEncoder, num_levels: int, hidden: Sequence[int],
                 dropout: float):
        super().__init__()
        self.encoder = encoder
        self.head = PolicyHead(pooled_width(encoder), num_levels, hidden, dropout)

    def features(self, image: torch.Tensor, previous_level: torch.Tensor) -> torch.Tensor:
        """Pooled encoder features (B, F) of images taken at ``previous_level``."""
        x, _ = pad_to_multiple(network_input(image, previous_level.view(-1)),
                               self.encoder.downsample_factor)
        levels = self.encoder(x)
        pooled = [f.mean(dim=(2, 3)) for f in levels]
        pooled.append(levels[-1].amax(dim=(2, 3)))
        return torch.cat(pooled, dim=1)

    def forward(self, image: torch.Tensor, previous_level: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(image, previous_level), previous_level)


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
