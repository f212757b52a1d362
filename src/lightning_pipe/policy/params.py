"""The policy stage's parameters (config block ``policy``), checked once, up front.

Every command takes the block as ``--params JSON``; a wrong value fails here with a
ConfigError naming ``policy.<key>`` before any file is read or written.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import defaults as schema_defaults

PREFIX = "policy"
# Keys of the config block that belong to the workflow, not to the commands: type-checked
# here so the whole block can be passed as --params, otherwise ignored.
WORKFLOW_KEYS = {"enabled": bool, "online": dict}
# Every default comes from the config schema (block ``policy``; levels and seed top-level).
_D: dict[str, Any] = schema_defaults("policy")
DEFAULT_LEVELS = tuple(schema_defaults("levels"))
CLASS_WEIGHTINGS = ("inverse_frequency", "none")
OBSERVATIONS = ("schedule", "every_level")  # which previous levels the tuples show (data.py)
TARGETS = ("oracle_level", "held_regret")  # what the loss imitates (train.py)


@dataclass(frozen=True)
class PolicyParams:
    """What the policy stage needs; defaults fit 1 Hz control of 10 Hz data on 2 CPU cores."""

    levels: tuple[float, ...] = tuple(schema_defaults("levels"))
    seed: int = schema_defaults("seed")
    # Data: (I_t at k*_{t-Δ}, k*_{t-Δ}) -> k*_t for every Δ in strides.
    strides: tuple[int, ...] = tuple(_D["strides"])
    observations: str = _D["observations"]
    input_width: int = _D["input_width"]
    input_height: int = _D["input_height"]
    sensor_noise: bool = _D["sensor_noise"]
    # Model.
    hidden: tuple[int, ...] = tuple(_D["hidden"])
    dropout: float = _D["dropout"]
    finetune_encoder: bool = _D["finetune_encoder"]
    # Training.
    epochs: int = _D["epochs"]
    batch_size: int = _D["batch_size"]
    learning_rate: float = _D["learning_rate"]
    encoder_learning_rate: float = _D["encoder_learning_rate"]
    weight_decay: float = _D["weight_decay"]
    class_weighting: str = _D["class_weighting"]
    label_smoothing: float = _D["label_smoothing"]
    targets: str = _D["targets"]
    regret_target_mass: float = _D["regret_target_mass"]
    validation_fraction: float = _D["validation_fraction"]
    # Deployment / rollouts (decision_interval: set by the workflow from the online rates).
    decision_interval: int = _D["decision_interval"]
    actuation_delay: int = _D["actuation_delay"]
    initial_level: float = _D["initial_level"]

    @property
    def num_levels(self) -> int:
        return len(self.levels)

    def level_index(self, level: float) -> int:
        """Index of the candidate level nearest to ``level``."""
        return min(range(self.num_levels), key=lambda i: abs(self.levels[i] - level))

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["levels"] = list(self.levels)
        d["strides"] = list(self.strides)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_json(cls, raw: Any) -> PolicyParams:
        """Parse the config block; an unknown key is an error (a typo must not be ignored)."""
        if raw is None:
            raw = {}
        if not isinstance(raw, Mapping):
            raise ConfigError(PREFIX, f"must be a mapping, got {type(raw).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(raw) - known - set(WORKFLOW_KEYS))
        if unknown:
            raise ConfigError(_key(unknown[0]), f"unknown key (known: "
                                                f"{', '.join(sorted(known | set(WORKFLOW_KEYS)))})")
        for name, kind in WORKFLOW_KEYS.items():
            if name in raw and not isinstance(raw[name], kind):
                raise ConfigError(_key(name), f"must be a {kind.__name__}, got {raw[name]!r}")
        params = cls(**{name: _check(name, value) for name, value in raw.items()
                        if name in known})
        params._check_together()
        return params

    def _check_together(self) -> None:
        if self.initial_level < self.levels[0] or self.initial_level > self.levels[-1]:
            raise ConfigError(f"{PREFIX}.initial_level",
                              f"{self.initial_level} is outside the levels {self.levels[0]}.."
                              f"{self.levels[-1]}")
        if self.targets == "held_regret" and self.label_smoothing > 0:
            raise ConfigError(f"{PREFIX}.label_smoothing",
                              "must be 0 with targets: held_regret (its soft target already "
                              "spreads the mass, by regret)")
        if self.actuation_delay > self.decision_interval:
            raise ConfigError(f"{PREFIX}.actuation_delay",
                              "must not exceed decision_interval (a command would be "
                              "overtaken by the next one)")


def _key(name: str) -> str:
    return f"{PREFIX}.{name}"


def _int(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(_key(name), f"must be an integer, got {value!r}")
    if value < low or (high is not None and value > high):
        bound = f">= {low}" if high is None else f"in {low}..{high}"
        raise ConfigError(_key(name), f"must be {bound}, got {value}")
    return value


def _float(name: str, value: Any, low: float, high: float, high_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(_key(name), f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < low or v > high or (high_open and v == high):
        raise ConfigError(_key(name), f"must be in [{low}, {high}{')' if high_open else ']'}, "
                                      f"got {value}")
    return v


def _bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(_key(name), f"must be true or false, got {value!r}")
    return value


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ConfigError(_key(name), f"must be one of {list(choices)}, got {value!r}")
    return str(value)


def _int_list(name: str, value: Any, low: int) -> tuple[int, ...]:
    if not isinstance(value, list | tuple) or not value:
        raise ConfigError(_key(name), f"must be a non-empty list of integers, got {value!r}")
    out = tuple(_int(name, v, low) for v in value)
    if len(set(out)) != len(out):
        raise ConfigError(_key(name), f"holds duplicates: {list(out)}")
    return out


def _check(name: str, value: Any) -> Any:
    if name == "levels":
        if not isinstance(value, list | tuple) or len(value) < 2:
            raise ConfigError(_key(name), "must be a list of at least 2 light levels")
        levels = tuple(_float(name, v, 0.0, 1.0) for v in value)
        if any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
            raise ConfigError(_key(name), f"must be strictly increasing, got {list(levels)}")
        return levels
    if name == "seed":
        return _int(name, value, 0)
    if name == "strides":
        return tuple(sorted(_int_list(name, value, 1)))
    if name in ("input_width", "input_height"):
        return _int(name, value, 8, 1024)
    if name in ("sensor_noise", "finetune_encoder"):
        return _bool(name, value)
    if name == "hidden":
        if isinstance(value, list | tuple) and not value:
            return ()
        return _int_list(name, value, 1)
    if name == "dropout":
        return _float(name, value, 0.0, 1.0, high_open=True)
    if name == "epochs":
        return _int(name, value, 1)
    if name == "batch_size":
        return _int(name, value, 1)
    if name in ("learning_rate", "encoder_learning_rate"):
        v = _float(name, value, 0.0, 10.0)
        if v <= 0:
            raise ConfigError(_key(name), "must be > 0")
        return v
    if name == "weight_decay":
        return _float(name, value, 0.0, 1.0)
    if name == "observations":
        return _choice(name, value, OBSERVATIONS)
    if name == "class_weighting":
        return _choice(name, value, CLASS_WEIGHTINGS)
    if name == "targets":
        return _choice(name, value, TARGETS)
    if name == "regret_target_mass":
        v = _float(name, value, 0.0, 1.0)
        if v <= 0 or v >= 1:
            raise ConfigError(_key(name), f"must be in (0, 1), got {value}")
        return v
    if name == "label_smoothing":
        return _float(name, value, 0.0, 1.0, high_open=True)
    if name == "validation_fraction":
        return _float(name, value, 0.0, 0.9)
    if name == "decision_interval":
        return _int(name, value, 1)
    if name == "actuation_delay":
        return _int(name, value, 1)  # a frame is exposed before it can be decided on
    if name == "initial_level":
        return _float(name, value, 0.0, 1.0)
    raise AssertionError(name)  # pragma: no cover - every known field is handled above
