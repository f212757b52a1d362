"""The ingest commands' sensor and input-file helpers (the generic checks are
:mod:`lightning_pipe.params`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lightning_pipe.errors import InputError
from lightning_pipe.params import SENSOR_FIELDS
from lightning_pipe.sensor import SensorModel


def build_sensor(source: str | Path, overrides: Mapping[str, float],
                 recorded: Mapping[str, Any], cfa: str | None, log: Any) -> SensorModel:
    """A SensorModel from the user's values first, then the recording's, else defaults.

    Black and white level have no defaults: without them the linear unit is undefined,
    so their absence is an InputError saying where they could have come from.
    """
    values: dict[str, Any] = {}
    for name in SENSOR_FIELDS:
        if name in overrides:
            values[name] = overrides[name]
        elif recorded.get(name) is not None:
            values[name] = recorded[name]
    missing = [n for n in ("black_level", "white_level") if n not in values]
    if missing:
        raise InputError(source, f"sensor {' and '.join(missing)} unknown: give them in the "
                                 "params' 'sensor' block or record them in the data")
    if "bit_depth" not in values:
        values["bit_depth"] = max(8, math.ceil(math.log2(int(values["white_level"]) + 1)))
    for name in ("full_well_e", "read_noise_e"):
        if name not in values:
            values[name] = getattr(SensorModel, name)
            log.warning("%s: sensor %s unknown, using the default %s", source, name, values[name])
    values["cfa"] = cfa or recorded.get("cfa") or SensorModel.cfa
    try:
        return SensorModel(**values)
    except (TypeError, ValueError) as exc:
        raise InputError(source, f"inconsistent sensor values {values}: {exc}") from exc


def file_fingerprint(path: str | Path) -> dict[str, Any]:
    """``{path, sha256, size}`` of an input file, recorded so outputs name their source."""
    from lightning_pipe.digest import file_sha256

    path = Path(path)
    return {"path": str(path), "sha256": file_sha256(path), "size": path.stat().st_size}
