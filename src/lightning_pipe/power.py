"""The power model of the light: ``P(k) = slope·k + intercept`` watts at level k.

One formula and one set of defaults (the paper's LED: 21.3636·k + 9.5455 W) for every
stage that reports or optimises power: the oracle's energy term, the evaluation tables and
the policy's summaries. The model is linear, so the mean power of a schedule is the power
at its mean level.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import defaults, filled

POWER_KEYS = ("slope", "intercept")
# The schema's ``power`` block holds the defaults (the paper's LED); written nowhere else.
DEFAULT_POWER: dict[str, float] = {k: float(v) for k, v in defaults("power").items()}


@dataclass(frozen=True)
class PowerModel:
    """Electrical power of the light at level k: ``slope·k + intercept`` watts."""

    slope: float = DEFAULT_POWER["slope"]
    intercept: float = DEFAULT_POWER["intercept"]

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, key: str = "power") -> PowerModel:
        """The config block ``power`` over the defaults; a bad value is a ConfigError naming it."""
        data = filled("power", data)
        if not isinstance(data, Mapping):
            raise ConfigError(key, f"must be a mapping with slope, intercept, got {data!r}")
        unknown = sorted(set(data) - set(POWER_KEYS))
        if unknown:
            raise ConfigError(f"{key}.{unknown[0]}", "unknown parameter; known: slope, intercept")
        out: dict[str, float] = {}
        for name in POWER_KEYS:
            v = data[name]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"{key}.{name}", f"must be a finite number >= 0, got {v!r}")
            out[name] = float(v)
        if out["slope"] + out["intercept"] <= 0:
            raise ConfigError(key, "slope + intercept must be > 0 (power at full light)")
        return cls(**out)

    def watts(self, levels: np.ndarray | float) -> np.ndarray:
        """Power in watts at each level."""
        return self.slope * np.asarray(levels, np.float64) + self.intercept

    def mean_watts(self, mean_level: float) -> float:
        """Mean power of a schedule whose mean level is ``mean_level`` (the model is linear)."""
        return float(self.slope * float(mean_level) + self.intercept)

    def normalised(self, levels: np.ndarray) -> np.ndarray:
        """P(k) / P(1): the dimensionless power the energy uses."""
        return self.watts(levels) / (self.slope + self.intercept)

    def to_json(self) -> dict[str, float]:
        return asdict(self)

