"""The ``--params`` argument of every stage: one JSON object (the stage's config block)."""

from __future__ import annotations

import json
from typing import Any

from lightning_pipe.errors import ConfigError


def parse_json_object(text: str | None, key: str = "params") -> dict[str, Any]:
    """A JSON object from the command line (empty when absent); ConfigError naming ``key``."""
    if text is None or not text.strip():
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(key, f"not valid JSON ({exc})") from exc
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(key, f"must be a JSON object, got {type(value).__name__}")
    return value
