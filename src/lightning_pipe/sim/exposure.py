"""The one fixed exposure of the virtual camera, chosen like the paper's: neutral on
average over the default scenarios at 50 % light, not per frame (no auto-exposure).

"Neutral" is the photographic average-metering definition: the mean linear luminance
(after clipping at white, ``lightning_pipe.imaging.mean_intensity``) over all sampled
frames of all scenarios equals ``NEUTRAL_MEAN`` = 0.18 (18 % grey).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lightning_pipe.imaging import mean_intensity
from lightning_pipe.sim.raycast import PinholeCamera
from lightning_pipe.sim.render import OnboardLight, Renderer, render_views
from lightning_pipe.sim.scenarios import build_scenario, scenario_names

NEUTRAL_MEAN = 0.18


def radiance_frames(names: Sequence[str], level: float, stride: int, camera: PinholeCamera,
                    light: OnboardLight | None = None, seed: int = 0) -> list[np.ndarray]:
    """Frames A + level * S at unit exposure (radiance in nits), every ``stride``-th pose."""
    frames = []
    for name in names:
        scenario = build_scenario(name, seed)
        renderer = Renderer(scenario.scene, camera, light, exposure=1.0)
        trajectory = scenario.trajectory()
        for i in range(0, len(trajectory), stride):
            (ambient, flash), = render_views(renderer, trajectory.matrices[i], stereo=False)
            frames.append(ambient + level * flash)
    return frames


def calibrate_exposure(names: Sequence[str] | None = None, level: float = 0.5,
                       stride: int = 10, camera: PinholeCamera | None = None,
                       light: OnboardLight | None = None,
                       target: float = NEUTRAL_MEAN) -> float:
    """Exposure gain (linear units per nit) whose sampled frames average ``target``.

    The mean luminance rises monotonically with the gain (clipping included), so a
    bisection in log-gain finds it.
    """
    frames = radiance_frames(names or scenario_names(), level, stride,
                             camera or PinholeCamera.scaled(80, 60), light)

    def mean_level(gain: float) -> float:
        return float(np.mean([mean_intensity(np.clip(f * gain, 0, 1)) for f in frames]))

    lo, hi = -12.0, 2.0  # log10 bounds of the gain
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if mean_level(10.0**mid) < target:
            lo = mid
        else:
            hi = mid
    return float(10.0 ** (0.5 * (lo + hi)))
