"""The CLID network: a U-Net that splits a linear image into ambient A and light map S_F.

Input: linear RGB (B, 3, H, W) in the linear unit (1.0 = clipping) and the capture level k
(B,). The network sees the image gamma-encoded (so dark and bright regions get comparable
numeric range) plus k as a constant 4th plane. A final 1x1 conv gives 4 channels (3 for A,
1 for the light) that the head turns into non-negative A and S_F:

- ``direct``: A = softplus(y_A), S_F = softplus(y_S) — the paper's literal form;
- ``ambient_ratio`` (default): the network predicts rho = A / (S_F·C_F) per pixel and
  channel, the ambient light relative to the onboard light at full power — a property of
  the scene point (its distance, the ambient irradiance there), not of the capture level.
  The capture splits as A = I·rho/(rho + k) and k·S_F·C_F = I·k/(rho + k)·g (g as below):
  all ambient at k = 0 by construction, the ambient share falling with k as physics says.
  Trained with the ``ratio`` head, the net learned k → share (share 1 at k = 0) and one
  small share for every image at k > 0 (measured: 3 % for scenes whose true share ranged
  0.4–72 %); here k cannot explain the share away;
- ``ratio``: the network predicts the *ambient share* of the observed light,
  A = I · sigmoid(y_A); the rest is the onboard light's, k·S_F·C_F = (I − A) · g, with
  g = 1 except at saturated pixels, where the capture hides how much light there was and
  g = 1 + softplus(y_S) ≥ 1 lets the light be brighter than what was recorded. So texture
  passes through at full resolution (a small CPU model need not re-synthesise it), A ≤ I
  (the light only adds light), and relighting to the input's own level reproduces the
  capture. A share of 0 is the naive baseline (scale the capture by the level ratio).
  With a one-channel S_F the light's part keeps the luminance of I − A and takes the
  colour C_F (the paper's model: the albedo colour of the light's contribution is not
  representable); ``light_channels: 3`` keeps its colour (an RGB light map; C_F is then
  unused and stays 1).

C_F is one learnable colour with positive entries and mean 1 (S_F carries the intensity).
The U-Net may run at a reduced resolution (``scale`` 2 or 4): the ratio head's share maps
are smooth (the light falls off with distance, ambient shading varies slowly), so they are
predicted small and upsampled, and multiplied with the full-resolution capture — texture
is kept exactly at a quarter of the compute. ``global_context`` fuses the image-wide mean
of the bottleneck features back in (how bright is the ambient light overall).
Input sizes need not be multiples of scale·2**depth: the input is padded (replicate) and
the outputs cropped back.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.imaging import GAMMA, LUMA

MIN_LEVEL = 0.05  # the ratio head divides by k; below this the light share is unobservable
SATURATED = 0.999  # a linear value at or above this was clipped by the sensor
_GAMMA_EPS = 1e-3


def gamma_encode(x: torch.Tensor) -> torch.Tensor:
    """Gamma 2.2 with a small offset so the gradient at 0 stays finite (loss space, inputs)."""
    x = x.clamp(0.0, 1.0)
    return (x + _GAMMA_EPS) ** GAMMA - _GAMMA_EPS**GAMMA


def luminance(x: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) -> (B, 1, H, W) with the project's luminance weights."""
    weights = torch.as_tensor(LUMA, dtype=x.dtype, device=x.device).view(1, 3, 1, 1)
    return (x * weights).sum(dim=1, keepdim=True)


def network_input(image: torch.Tensor, level: torch.Tensor) -> torch.Tensor:
    """The 4-channel network input: gamma-encoded RGB and k as a constant plane."""
    b, _, h, w = image.shape
    k = level.to(image.dtype).view(b, 1, 1, 1).expand(b, 1, h, w)
    return torch.cat([gamma_encode(image), k], dim=1)


def saturation_weight(image: torch.Tensor, ramp: int) -> torch.Tensor:
    """(B, 1, H, W) in [0, 1]: where the capture was clipped, rising from its border inward.

    A clipped region hides how much light there was, but at its border the light was just
    at the clipping level, and it grows inward. A weight of 1 everywhere inside would put a
    step at every border once relit darker (a seam SSIM punishes, measured on 100→50);
    the fraction of clipped pixels in a (2·ramp+1)² window ramps it instead (0: no ramp).
    """
    clipped = (image.amax(dim=1, keepdim=True) >= SATURATED).to(image.dtype)
    if ramp <= 0:
        return clipped
    size = 2 * ramp + 1
    return clipped * F.avg_pool2d(clipped, size, stride=1, padding=ramp, count_include_pad=False)


def relight_torch(ambient: torch.Tensor, light: torch.Tensor, colour: torch.Tensor,
                  level: torch.Tensor) -> torch.Tensor:
    """I^k = A + k·S_F·C_F for (B, 3, H, W), (B, 1, H, W), (3,), (B,) or (B, T) levels.

    Unclipped: the losses treat the sensor's saturation themselves (see losses.py); the
    numpy twin is ``lightning_pipe.relight.relight``.
    """
    flash = light * colour.view(1, 3, 1, 1)
    if level.ndim == 1:
        return ambient + level.view(-1, 1, 1, 1) * flash
    return ambient[:, None] + level[:, :, None, None, None] * flash[:, None]


class _Block(nn.Sequential):
    """Two 3x3 convolutions with SiLU: the unit of every U-Net level.

    He-initialised: PyTorch's default conv init shrinks activations layer by layer, and
    through a dozen layers without normalisation the output barely depends on the input,
    so the net would start (and long stay) predicting one share for every image.
    """

    def __init__(self, c_in: int, c_out: int, norm: str = "none"):
        layers: list[nn.Module] = []
        for a, b in ((c_in, c_out), (c_out, c_out)):
            layers.append(nn.Conv2d(a, b, 3, padding=1))
            if norm == "batch":
                layers.append(nn.BatchNorm2d(b))
            layers.append(nn.SiLU(inplace=True))
        super().__init__(*layers)
        for layer in self:
            if isinstance(layer, nn.Conv2d):
                nn.init.kaiming_normal_(layer.weight, nonlinearity="relu")
                assert layer.bias is not None
                nn.init.zeros_(layer.bias)


class CLIDEncoder(nn.Module):
    """The contracting half of the U-Net; the policy reuses it as a visual encoder.

    ``forward(x4)`` takes the 4-channel input (see :func:`network_input`) already padded to a
    multiple of ``downsample_factor`` and returns the features of every level, finest first;
    the last one is the bottleneck with ``out_channels`` channels.
    """

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        # Input pixels per network pixel: config.scale, times the ratio of the frame size to
        # the training size when frames are larger (see match_resolution).
        self.input_scale = config.scale
        self.stem = _Block(4, config.channels(0), config.norm)
        self.down = nn.ModuleList(
            _Block(config.channels(i - 1), config.channels(i), config.norm)
            for i in range(1, config.depth + 1)
        )

    @property
    def out_channels(self) -> int:
        return self.config.channels(self.config.depth)

    @property
    def downsample_factor(self) -> int:
        """Bottleneck pixels per input pixel along each axis (input scale x 2**depth)."""
        return self.input_scale * 2**self.config.depth

    def prepare(self, image: torch.Tensor, level: torch.Tensor) -> torch.Tensor:
        """Linear images (B, 3, H, W) -> padded, downscaled 4-channel network input."""
        padded, _ = pad_to_multiple(image, self.downsample_factor)
        if self.input_scale > 1:  # average in linear space: what a smaller sensor would see
            padded = F.avg_pool2d(padded, self.input_scale)
        return network_input(padded, level)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        features = [self.stem(x)]
        for block in self.down:
            features.append(block(F.max_pool2d(features[-1], 2)))
        return features

    def encode(self, image: torch.Tensor, level: torch.Tensor) -> torch.Tensor:
        """Bottleneck features (B, out_channels, ceil(H/f), ceil(W/f)) of linear images."""
        return self.forward(self.prepare(image, level))[-1]


def pad_to_multiple(x: torch.Tensor, multiple: int) -> tuple[torch.Tensor, tuple[int, int]]:
    """Replicate-pad H and W up to a multiple; returns the padded tensor and the original size."""
    h, w = x.shape[-2:]
    ph, pw = (-h) % multiple, (-w) % multiple
    if ph or pw:
        x = F.pad(x, (0, pw, 0, ph), mode="replicate")
    return x, (h, w)


class CLIDNet(nn.Module):
    """U-Net with skip connections -> (A, S_F), plus the learnable light colour C_F."""

    # The image-level ρ calibration fitted after fine-tuning (clid/calibrate.py), if any.
    rho_calibration: dict[str, float] | None = None

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        self.encoder = CLIDEncoder(config)
        self.up = nn.ModuleList(
            _Block(config.channels(i) + config.channels(i - 1), config.channels(i - 1), config.norm)
            for i in range(config.depth, 0, -1)
        )
        deepest = config.channels(config.depth)
        self.context = nn.Conv2d(2 * deepest, deepest, 1) if config.global_context else None
        if self.context is not None:
            nn.init.kaiming_normal_(self.context.weight, nonlinearity="relu")
            assert self.context.bias is not None
            nn.init.zeros_(self.context.bias)
        light_outputs = config.light_channels if config.head == "direct" else 1
        self.head = nn.Conv2d(config.channels(0), 3 + light_outputs, 1)
        self.colour_raw = nn.Parameter(torch.zeros(3))
        with torch.no_grad():
            # Ratio heads: start near the naive baseline (ambient share sigmoid(-2) = 0.12;
            # ambient_ratio: rho = e^-2, share 0.21 at k = 0.5; saturated pixels 1.7x
            # brighter than recorded); direct head: small dark maps.
            bias = [-3.0] * (3 + light_outputs) if config.head == "direct" else [-2.0, -2.0, -2.0, 0.0]
            assert self.head.bias is not None
            self.head.bias.copy_(torch.tensor(bias))

    @property
    def light_colour(self) -> torch.Tensor:
        """C_F: positive, mean 1."""
        c = F.softplus(self.colour_raw)
        return 3.0 * c / c.sum()

    def encode(self, image: torch.Tensor, level: torch.Tensor) -> torch.Tensor:
        """Bottleneck features of linear images at capture level ``level`` (B,)."""
        return self.encoder.encode(image, level)

    def match_resolution(self, height: int, train_height: int | None) -> int:
        """Run the U-Net at the pixel density it was trained at; returns the input scale.

        A frame twice the training size (same field of view) is pooled twice as much, so
        the network sees objects at the size it learned them (convolutions do not care
        about the image size, only about what a pixel covers).
        """
        factor = max(1, round(height / train_height)) if train_height else 1
        self.encoder.input_scale = self.config.scale * factor
        return self.encoder.input_scale

    def forward(self, image: torch.Tensor, level: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Linear (B, 3, H, W) at levels (B,) -> A (B, 3, H, W), S_F (B, 1, H, W)."""
        h, w = image.shape[-2:]
        features = self.encoder(self.encoder.prepare(image, level))
        y = features[-1]
        if self.context is not None:  # image-wide context: how much ambient light is there?
            pooled = y.mean(dim=(2, 3), keepdim=True).expand_as(y)
            y = F.silu(self.context(torch.cat([y, pooled], dim=1)))
        for block, skip in zip(self.up, reversed(features[:-1]), strict=True):
            y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            y = block(torch.cat([y, skip], dim=1))
        y = self.head(y)
        scale = self.encoder.input_scale
        if scale > 1:  # share maps are smooth: upsample them, not the image
            y = F.interpolate(y, scale_factor=scale, mode="bilinear",
                              align_corners=False)
        y = y[..., :h, :w]
        if self.config.head == "direct":
            return F.softplus(y[:, :3]), F.softplus(y[:, 3:])
        observed = image.clamp(min=0.0)
        k = level.to(image.dtype).view(-1, 1, 1, 1)
        if self.config.head == "ambient_ratio":
            # rho = A / (S_F·C_F): ambient relative to the light at full power, a property
            # of the scene point (distance, ambient irradiance), not of the capture level.
            # The share of the capture that is ambient follows as rho / (rho + k): exactly
            # 1 at k = 0, falling with k as physics says, for any rho the net predicts.
            rho = torch.exp(y[:, :3].clamp(-12.0, 8.0))
            share = rho / (rho + k)
        else:
            share = torch.sigmoid(y[:, :3])
        ambient = observed * share
        # The ramp is in training pixels: frames pooled more to match the training density
        # (match_resolution) get a proportionally wider one.
        ramp = self.config.saturation_ramp * (self.encoder.input_scale // self.config.scale)
        gain = 1.0 + saturation_weight(observed, ramp) * F.softplus(y[:, 3:])
        if self.config.head == "ambient_ratio":
            flash = observed * gain / (rho + k)  # S_F·C_F = (I − A)/k, finite at k = 0
        else:
            flash = (observed - ambient) * gain / k.clamp(min=MIN_LEVEL)
        colour = self.light_colour.view(1, 3, 1, 1)
        if self.config.light_channels == 3:
            return ambient, flash / colour
        return ambient, luminance(flash) / luminance(colour)
