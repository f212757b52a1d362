"""The CLID stage's parameters: one ``clid`` block of config.yaml, checked key by key.

Every command of the stage receives the whole block as ``--params JSON`` and reads the part
it needs; missing keys take the defaults below, unknown or ill-typed keys are a ConfigError
naming the key (``clid.finetune.weights.zero``), so a typo never silently does nothing.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import defaults as schema_defaults
from lightning_pipe.params import parse_json_object

PREFIX = "clid"
HEADS = ("ambient_ratio", "ratio", "direct")

# Every default lives in the config schema (lightning_pipe/schemas/config.schema.yaml, block
# ``clid``, with the comments on each key); loss weights: total = rec·L_rec + amb·L_amb
# + amb_log·L_amb_log + aux·(zero·L_zero + cons·L_cons).
DEFAULTS: dict[str, Any] = schema_defaults("clid")
_MODEL = DEFAULTS["model"]


def _check(value: Any, default: Any, key: str) -> Any:
    """Merge ``value`` onto ``default`` recursively, refusing unknown keys and wrong types."""
    if isinstance(default, dict):
        if not isinstance(value, Mapping):
            raise ConfigError(key, f"must be a mapping, got {type(value).__name__}")
        unknown = sorted(set(value) - set(default))
        if unknown:
            raise ConfigError(f"{key}.{unknown[0]}", f"unknown key (known: {', '.join(sorted(default))})")
        return {k: _check(value[k], d, f"{key}.{k}") if k in value else copy.deepcopy(d)
                for k, d in default.items()}
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"must be a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {value!r}")
        return value
    if isinstance(default, list):
        if not isinstance(value, list | tuple):
            raise ConfigError(key, f"must be a list, got {value!r}")
        return list(value)
    raise TypeError(f"no checker for default of {key}")  # pragma: no cover


def _positive(cfg: Mapping[str, Any], key: str, name: str, minimum: float = 1) -> None:
    if cfg[name] < minimum:
        raise ConfigError(f"{key}.{name}", f"must be >= {minimum}, got {cfg[name]}")


def _levels_pair_list(value: list, key: str) -> list[tuple[float, float]]:
    pairs = []
    for i, item in enumerate(value):
        if (not isinstance(item, list | tuple) or len(item) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in item)
                or not all(0.0 <= v <= 1.0 for v in item)):
            raise ConfigError(f"{key}[{i}]", f"must be [from_level, to_level] in [0, 1], got {item!r}")
        if item[0] <= 0.0:
            raise ConfigError(f"{key}[{i}]", "the input level must be > 0 (nothing to relight at 0)")
        pairs.append((float(item[0]), float(item[1])))
    if not pairs:
        raise ConfigError(key, "needs at least one transition")
    return pairs


@dataclass(frozen=True)
class ModelConfig:
    """What fixes the architecture: a checkpoint is only loadable into the same config."""

    depth: int = _MODEL["depth"]
    base_channels: int = _MODEL["base_channels"]
    max_channels: int = _MODEL["max_channels"]
    head: str = _MODEL["head"]
    scale: int = _MODEL["scale"]
    global_context: bool = _MODEL["global_context"]
    light_channels: int = _MODEL["light_channels"]
    norm: str = _MODEL["norm"]
    saturation_ramp: int = _MODEL["saturation_ramp"]

    def __post_init__(self) -> None:
        if not 1 <= self.depth <= 6:
            raise ConfigError(f"{PREFIX}.model.depth", f"must be in 1..6, got {self.depth}")
        if self.base_channels < 1 or self.max_channels < self.base_channels:
            raise ConfigError(f"{PREFIX}.model.base_channels",
                              "need 1 <= base_channels <= max_channels")
        if self.light_channels not in (1, 3):
            raise ConfigError(f"{PREFIX}.model.light_channels",
                              f"must be 1 or 3, got {self.light_channels}")
        if not 0 <= self.saturation_ramp <= 16:
            raise ConfigError(f"{PREFIX}.model.saturation_ramp",
                              f"must be in 0..16 pixels, got {self.saturation_ramp}")
        if self.norm not in ("none", "batch"):
            raise ConfigError(f"{PREFIX}.model.norm", f"must be 'none' or 'batch', got {self.norm!r}")
        if self.scale not in (1, 2, 4):
            raise ConfigError(f"{PREFIX}.model.scale", f"must be 1, 2 or 4, got {self.scale}")
        if self.head not in HEADS:
            raise ConfigError(f"{PREFIX}.model.head",
                              f"must be one of {', '.join(HEADS)}, got {self.head!r}")

    def channels(self, level: int) -> int:
        return min(self.base_channels * 2**level, self.max_channels)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> ModelConfig:
        return cls(**_check(dict(d), DEFAULTS["model"], f"{PREFIX}.model"))


def parse_params(params: str | Mapping[str, Any] | None) -> dict[str, Any]:
    """The full, checked parameter block (defaults filled in) from JSON text or a mapping."""
    raw = params if isinstance(params, Mapping) else parse_json_object(params, f"{PREFIX}.params")
    cfg = _check(raw, DEFAULTS, PREFIX)
    if cfg["device"] not in ("cpu", "cuda") and not cfg["device"].startswith("cuda:"):
        raise ConfigError(f"{PREFIX}.device", f"must be 'cpu' or 'cuda[:N]', got {cfg['device']!r}")
    ModelConfig(**cfg["model"])
    for section in ("loss",):
        for name, value in cfg[section].items():
            if value < 0:
                raise ConfigError(f"{PREFIX}.{section}.{name}", "must be >= 0")
    if cfg["loss"]["linear"] + cfg["loss"]["gamma"] <= 0:
        raise ConfigError(f"{PREFIX}.loss", "linear + gamma weights must be > 0")
    for stage in ("pretrain", "finetune"):
        key = f"{PREFIX}.{stage}"
        st = cfg[stage]
        _positive(st, key, "steps", 0)
        _positive(st, key, "batch_size")
        if not st["lr"] > 0:
            raise ConfigError(f"{key}.lr", "must be > 0")
        crop = st["crop"]
        if (len(crop) != 2 or not all(isinstance(c, int) and not isinstance(c, bool) for c in crop)
                or min(crop) < 8):
            raise ConfigError(f"{key}.crop", f"must be [height, width], integers >= 8, got {crop!r}")
        for name in ("ambient_gain", "light_gain"):
            gain = st[name]
            if (len(gain) != 2 or not all(isinstance(g, int | float) and not isinstance(g, bool)
                                          for g in gain) or not 0 < gain[0] <= gain[1]):
                raise ConfigError(f"{key}.{name}", f"must be [low, high] with 0 < low <= high, got {gain!r}")
        for name, value in st["weights"].items():
            if value < 0:
                raise ConfigError(f"{key}.weights.{name}", f"must be >= 0, got {value}")
    if cfg["pretrain"]["targets"] < 2:
        raise ConfigError(f"{PREFIX}.pretrain.targets", "must be >= 2 (levels 0 and 1)")
    _positive(cfg["finetune"], f"{PREFIX}.finetune", "curve_every", 0)
    _positive(cfg["finetune"], f"{PREFIX}.finetune", "curve_scenes")
    if not 0.0 < cfg["finetune"]["heldout_fraction"] < 1.0:
        raise ConfigError(f"{PREFIX}.finetune.heldout_fraction", "must be in (0, 1)")
    _positive(cfg["relight"], f"{PREFIX}.relight", "batch_size")
    window = cfg["denoise"]["window"]
    if window < 3 or window % 2 == 0:
        raise ConfigError(f"{PREFIX}.denoise.window", f"must be odd and >= 3, got {window}")
    _positive(cfg["eval"], f"{PREFIX}.eval", "batch_size")
    _positive(cfg["eval"], f"{PREFIX}.eval", "orb_features")
    _positive(cfg["eval"], f"{PREFIX}.eval", "figure_steps", 2)
    cfg["eval"]["transitions"] = _levels_pair_list(cfg["eval"]["transitions"],
                                                   f"{PREFIX}.eval.transitions")
    return cfg


def model_config(cfg: Mapping[str, Any]) -> ModelConfig:
    return ModelConfig(**cfg["model"])
