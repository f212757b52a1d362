"""The oracle's energy terms from the score cache, the weights and the power model.

``U_t(k) = λ_D D_t(k) + λ_P P(k)`` and ``V_t(k, l) = λ_M (1 − M_t,t+1(k, l)) + λ_S |k − l|``,
with k, l the light *levels* (in [0, 1], not indices) in the smoothness term.

Power is normalised for the cost: ``P(k) = (slope·k + intercept) / (slope + intercept)``,
i.e. watts divided by the watts at full light, so P(1) = 1 and λ_P weighs a quantity of
the same order as D and 1 − M whatever the lamp. The intercept (the robot's draw with the
light off) is not neutral: a step of light costs ``λ_P·slope / (slope + intercept)``, so a
larger intercept makes light cheaper against D and M at the same λ_P and moves the optimum
(the constant part, ``T·λ_P·intercept / (slope + intercept)``, is the same for every
schedule). λ_P is tuned for the configured power model; change the model and retune. The
model and its defaults live in :mod:`lightning_pipe.power`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.errors import ConfigError, InputError, read_text_input
from lightning_pipe.power import PowerModel

WEIGHT_KEYS = ("lambda_D", "lambda_P", "lambda_M", "lambda_S")


@dataclass(frozen=True)
class Weights:
    lambda_D: float
    lambda_P: float
    lambda_M: float
    lambda_S: float

    @classmethod
    def from_mapping(cls, data: Any, key: str = "weights") -> Weights:
        """Checked weights: all four present, finite, >= 0, not all zero.

        A tuned-weights file may nest them under ``weights`` (``{"weights": {...}, ...}``).
        """
        if isinstance(data, Mapping) and "weights" in data and isinstance(data["weights"], Mapping):
            data = data["weights"]
            key = f"{key}.weights"
        if not isinstance(data, Mapping):
            raise ConfigError(key, f"must be a mapping with {list(WEIGHT_KEYS)}, got {data!r}")
        unknown = [str(name) for name in data if name not in WEIGHT_KEYS]
        if unknown:
            raise ConfigError(f"{key}.{unknown[0]}", "unknown key (need exactly lambda_D, "
                                                     "lambda_P, lambda_M, lambda_S)")
        values = {}
        for name in WEIGHT_KEYS:
            if name not in data:
                raise ConfigError(f"{key}.{name}", "is missing (need lambda_D, lambda_P, "
                                                   "lambda_M, lambda_S)")
            v = data[name]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"{key}.{name}", f"must be a finite number, got {v!r}")
            if v < 0:
                raise ConfigError(f"{key}.{name}", f"must be >= 0 (energy weights are "
                                                   f"non-negative), got {v!r}")
            values[name] = float(v)
        if not any(values.values()):
            raise ConfigError(key, "all weights are zero: every schedule would be optimal")
        return cls(**values)

    def to_json(self) -> dict[str, float]:
        return asdict(self)


def read_weights_file(path: str | Path) -> Weights:
    """Weights from a JSON or YAML file (the tuning stage's output, or hand-written)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "weights file does not exist")
    text = read_text_input(path)
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            data = _load_yaml_unique_keys(text)
        else:
            data = json.loads(text, object_pairs_hook=_unique_keys_object)
    except Exception as exc:  # yaml.YAMLError, json.JSONDecodeError, a duplicate key
        raise InputError(path, f"not readable as {path.suffix or 'JSON'} "
                               f"({_one_line(exc)})") from exc
    try:
        return Weights.from_mapping(data, key=str(path))
    except ConfigError as exc:
        raise InputError(path, exc.problem if exc.key == str(path) else
                         f"{exc.key.removeprefix(str(path) + '.')}: {exc.problem}") from exc


def _unique_keys_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object, refusing a key given twice (json keeps the last one silently)."""
    out: dict[str, Any] = {}
    for name, value in pairs:
        if name in out:
            raise ValueError(f"key {name!r} given twice")
        out[name] = value
    return out


def _load_yaml_unique_keys(text: str) -> Any:
    """``yaml.safe_load``, refusing a mapping key given twice (PyYAML keeps the last one)."""
    import yaml
    from yaml.constructor import ConstructorError

    class UniqueKeyLoader(yaml.SafeLoader):
        def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
            seen: set[Any] = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue                  # "<<" merges may be overridden: not a duplicate
                name = self.construct_object(key_node, deep=deep)
                try:
                    if name in seen:
                        raise ConstructorError("while constructing a mapping", node.start_mark,
                                               f"found key {name!r} twice", key_node.start_mark)
                    seen.add(name)
                except TypeError:             # unhashable: the base loader says so
                    pass
            return super().construct_mapping(node, deep=deep)

    return yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass


def _one_line(exc: Exception) -> str:
    """A parse error in one line: YAML's problem and where (its message spans lines)."""
    problem = getattr(exc, "problem", None)
    mark = getattr(exc, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    return " ".join(str(exc).split())


def energy_terms(D: np.ndarray, M: np.ndarray, levels: np.ndarray, weights: Weights,
                 power: PowerModel) -> tuple[np.ndarray, np.ndarray]:
    """(unary (T, K), pairwise (T−1, K, K)) float64 of the oracle's energy."""
    D = np.asarray(D, np.float64)
    M = np.asarray(M, np.float64)
    levels = np.asarray(levels, np.float64)
    k = len(levels)
    if D.ndim != 2 or D.shape[1] != k:
        raise ValueError(f"D must be (T, {k}), got {D.shape}")
    if M.shape != (D.shape[0] - 1, k, k):
        raise ValueError(f"M must be {(D.shape[0] - 1, k, k)}, got {M.shape}")
    unary = weights.lambda_D * D + weights.lambda_P * power.normalised(levels)[None, :]
    jump = np.abs(levels[:, None] - levels[None, :])
    pairwise = weights.lambda_M * (1.0 - M) + weights.lambda_S * jump[None, :, :]
    return unary, pairwise


def schedule_energy_from_scores(scores: Mapping[str, np.ndarray], level_index: np.ndarray,
                                levels: np.ndarray, weights: Weights | Mapping[str, Any],
                                power: PowerModel | Mapping[str, Any] | None = None,
                                calibration: Any = None) -> float:
    """E(k_1:T) of any schedule (oracle, policy, constant) under the oracle's energy.

    ``calibration`` (an :class:`~lightning_pipe.oracle.solve.EnergyCalibration`) maps the
    raw cache to the terms the oracle minimised; without it the raw terms are used.
    """
    from lightning_pipe.oracle.dp import schedule_energy

    w = weights if isinstance(weights, Weights) else Weights.from_mapping(weights)
    p = power if isinstance(power, PowerModel) else PowerModel.from_mapping(power)
    if calibration is None:
        unary, pairwise = energy_terms(scores["D"], scores["M"], levels, w, p)
    else:  # the oracle's own energy, untrusted levels priced out
        unary, pairwise = calibration.energy(scores["D"], scores["M"], levels, w, p)
    return schedule_energy(level_index, unary, pairwise)
