"""Policy checkpoints: weights + the config that fixes the network and its inputs.

Like CLID's, they hold only tensors, numbers, strings, lists and dicts and load with
``weights_only=True``. The config records the levels, the input size and the encoder
architecture, so a checkpoint trained for another level set or input size is refused by
name instead of silently producing indices into the wrong level list.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from lightning_pipe.atomic import atomic_path
from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.clid.model import CLIDEncoder
from lightning_pipe.errors import ConfigError, InputError, first_line
from lightning_pipe.policy.model import IlluminationPolicy
from lightning_pipe.policy.params import PolicyParams

FORMAT = "lightning_pipe.policy/1"
_CONFIG_FIELDS = ("levels", "input_width", "input_height", "hidden", "dropout", "encoder")


def policy_config(params: PolicyParams, encoder_config: ModelConfig) -> dict[str, Any]:
    """What a checkpoint must agree with to be used under ``params``."""
    return {
        "levels": [float(k) for k in params.levels],
        "input_width": params.input_width,
        "input_height": params.input_height,
        "hidden": list(params.hidden),
        "dropout": params.dropout,
        "encoder": encoder_config.to_json(),
    }


def build_policy(config: Mapping[str, Any]) -> IlluminationPolicy:
    """A fresh (untrained) network of a checkpoint config."""
    encoder = CLIDEncoder(ModelConfig.from_json(config["encoder"]))
    return IlluminationPolicy(encoder, len(config["levels"]), config["hidden"],
                              float(config["dropout"]))


def save_policy(path: str | Path, model: IlluminationPolicy, config: Mapping[str, Any],
                extra: Mapping[str, Any]) -> None:
    """Write atomically: ``state_dict``, ``config``, ``format`` plus ``extra`` fields."""
    payload = {
        **dict(extra),
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "config": dict(config),
        "format": FORMAT,
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
        try:  # a field that needs pickled code would make the file unloadable later
            torch.load(tmp, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise ValueError(f"{path}: checkpoint fields are not weights_only-safe ({exc})"
                             ) from exc


def _mismatches(found: Mapping[str, Any], params: PolicyParams) -> list[str]:
    problems = []
    levels = [float(k) for k in found["levels"]]
    if len(levels) != params.num_levels or any(
            not math.isclose(a, b, abs_tol=1e-6) for a, b in zip(levels, params.levels, strict=False)):
        problems.append(f"levels {levels} (config: {list(params.levels)})")
    size = (int(found["input_width"]), int(found["input_height"]))
    if size != (params.input_width, params.input_height):
        problems.append(f"input size {size[0]}x{size[1]} "
                        f"(config: {params.input_width}x{params.input_height})")
    return problems


def load_policy(path: str | Path, params: PolicyParams | None = None
                ) -> tuple[IlluminationPolicy, dict[str, Any]]:
    """The network (eval mode) and the checkpoint's other fields.

    With ``params``, refuse a checkpoint trained for other levels or another input size.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "policy checkpoint does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for bad files (pickle, zip, EOF)
        raise InputError(path, f"not a readable torch checkpoint ({type(exc).__name__}: "
                               f"{first_line(exc)})") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise InputError(path, f"checkpoint format is {found!r}, expected {FORMAT!r}")
    config = payload.get("config")
    if not isinstance(config, dict) or any(f not in config for f in _CONFIG_FIELDS):
        raise InputError(path, f"checkpoint config lacks one of {list(_CONFIG_FIELDS)}")
    try:
        problems = _mismatches(config, params) if params is not None else []
    except (TypeError, ValueError) as exc:  # a hand-edited config: levels or size not numbers
        raise InputError(path, f"checkpoint config holds unusable levels or input size "
                               f"({first_line(exc)})") from exc
    if problems:
        raise InputError(path, "policy checkpoint is of another config: " + "; ".join(problems))
    try:
        model = build_policy(config)
    except (ConfigError, TypeError, ValueError) as exc:
        raise InputError(path, f"checkpoint holds an unusable config ({exc})") from exc
    state = payload.get("state_dict")
    if not isinstance(state, dict):
        raise InputError(path, "checkpoint lacks 'state_dict'")
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    wrong = sorted(k for k in set(own) & set(state)
                   if not isinstance(state[k], torch.Tensor) or state[k].shape != own[k].shape)
    if missing or unexpected or wrong:
        example = (missing or unexpected or wrong)[0]
        raise InputError(path, f"weights do not fit the config: {len(missing)} missing, "
                               f"{len(unexpected)} unexpected, {len(wrong)} of the wrong shape "
                               f"(e.g. {example})")
    model.load_state_dict(state, strict=True)
    for name, tensor in model.state_dict().items():
        if tensor.is_floating_point() and not torch.isfinite(tensor).all():
            raise InputError(path, f"weights hold NaN or infinity ({name})")
    model.eval()
    return model, {k: v for k, v in payload.items() if k != "state_dict"}
