"""CLID checkpoints: weights + model config + light colour + format tag, safe to load.

Checkpoints hold only tensors, numbers, strings, lists and dicts, so they load with
``torch.load(..., weights_only=True)`` (no pickled code runs). Every way a checkpoint can
be unusable — not a checkpoint, another format, another architecture or config, damaged
weights — becomes an InputError naming the file and the mismatch.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from lightning_pipe.atomic import atomic_path
from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.clid.model import CLIDEncoder, CLIDNet
from lightning_pipe.errors import ConfigError, InputError, first_line

FORMAT = "lightning_pipe.clid/1"


def save_checkpoint(path: str | Path, model: CLIDNet, extra: Mapping[str, Any]) -> None:
    """Write atomically: ``state_dict``, ``config``, ``light_colour``, ``format`` + ``extra``."""
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    payload = {
        **dict(extra),
        "state_dict": state,
        "config": model.config.to_json(),
        "light_colour": [float(c) for c in model.light_colour.detach().cpu()],
        "format": FORMAT,
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint's dictionary, checked for format and required fields."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "checkpoint does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for bad files (pickle, zip, EOF)
        raise InputError(path, f"not a readable torch checkpoint ({type(exc).__name__}: "
                               f"{first_line(exc)})") from exc
    if not isinstance(payload, dict):
        raise InputError(path, f"checkpoint holds a {type(payload).__name__}, expected a dict")
    if payload.get("format") != FORMAT:
        raise InputError(path, f"checkpoint format is {payload.get('format')!r}, expected {FORMAT!r}")
    for field in ("state_dict", "config", "light_colour"):
        if field not in payload:
            raise InputError(path, f"checkpoint lacks '{field}'")
    config = payload["config"]
    missing = sorted(set(ModelConfig.__dataclass_fields__) - set(config)) \
        if isinstance(config, dict) else []
    if missing:  # written by an older CLID whose defaults may have meant something else
        raise InputError(path, f"checkpoint config lacks {', '.join(missing)} (written by an "
                               "older CLID version): retrain it")
    try:
        payload["model_config"] = ModelConfig.from_json(config)
    except (ConfigError, TypeError) as exc:
        raise InputError(path, f"checkpoint holds an unusable model config ({exc})") from exc
    size = payload.get("image_size")
    if size is not None and not (isinstance(size, list | tuple) and len(size) == 2 and all(
            isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise InputError(path, f"checkpoint image_size must be [height, width] in pixels, "
                               f"got {size!r}")
    return payload


def _check_expected(path: Path, found: ModelConfig, expected: ModelConfig | None) -> None:
    if expected is None or expected == found:
        return
    diffs = [f"{k}={v!r} (params ask for {expected.to_json()[k]!r})"
             for k, v in found.to_json().items() if expected.to_json()[k] != v]
    raise InputError(path, "checkpoint is of another architecture: " + ", ".join(diffs))


def _load_state(path: Path, module: torch.nn.Module, state: Mapping[str, torch.Tensor]) -> None:
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    wrong = sorted(k for k in set(own) & set(state)
                   if not isinstance(state[k], torch.Tensor) or state[k].shape != own[k].shape)
    if missing or unexpected or wrong:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)} tensors (e.g. {missing[0]})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected tensors (e.g. {unexpected[0]})")
        if wrong:
            parts.append(f"{len(wrong)} tensors of the wrong shape (e.g. {wrong[0]})")
        raise InputError(path, "weights do not fit the model config: " + "; ".join(parts))
    module.load_state_dict(state, strict=True)
    for name, tensor in module.state_dict().items():
        if tensor.is_floating_point() and not torch.isfinite(tensor).all():
            raise InputError(path, f"weights hold NaN or infinity ({name})")


def load_model(path: str | Path, expected: ModelConfig | None = None,
               device: str | torch.device = "cpu") -> tuple[CLIDNet, dict[str, Any]]:
    """A CLIDNet (eval mode) from a checkpoint, and the checkpoint's other fields.

    ``expected``: the model config the command's params ask for; a checkpoint of another
    architecture or config (head, light channels, norm, ...) is refused, because relighting
    with it would silently produce another model's tables. Every command that relights or
    scores relighting passes it (``relight``, ``relight-eval``); ``None`` is for inspection
    tools and for the policy, whose visual encoder may come from any CLID checkpoint and
    records the encoder config it was built with.
    """
    path = Path(path)
    payload = read_checkpoint(path)
    config = payload["model_config"]
    _check_expected(path, config, expected)
    model = CLIDNet(config)
    _load_state(path, model, payload["state_dict"])
    model.eval()
    meta = {k: v for k, v in payload.items() if k != "state_dict"}
    calibration = meta.get("rho_calibration")
    if calibration is not None:  # image-level ρ calibration fitted after fine-tuning
        if not (isinstance(calibration, dict) and all(
                isinstance(calibration.get(k), float | int) for k in ("a", "b"))):
            raise InputError(path, f"checkpoint holds an unusable rho_calibration {calibration!r}")
        model.rho_calibration = {"a": float(calibration["a"]), "b": float(calibration["b"])}
    return model.to(device), meta


def load_encoder(path: str | Path, device: str | torch.device = "cpu",
                 expected: ModelConfig | None = None) -> CLIDEncoder:
    """The CLID encoder alone (eval mode), e.g. as the policy's pretrained visual encoder.

    ``expected``: refuse a checkpoint of another model config (as ``load_model``).
    """
    path = Path(path)
    payload = read_checkpoint(path)
    _check_expected(path, payload["model_config"], expected)
    encoder = CLIDEncoder(payload["model_config"])
    prefix = "encoder."
    state = {k[len(prefix):]: v for k, v in payload["state_dict"].items() if k.startswith(prefix)}
    _load_state(path, encoder, state)
    encoder.eval()
    return encoder.to(device)
