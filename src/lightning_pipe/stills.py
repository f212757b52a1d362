# SPDX-License-Identifier: GPL-3.0-or-later
"""How the virtual robot names its stills, read by the simulator and by CLID's split.

A simulated still is ``{purpose}{index:04d}_{building}``: ``purpose`` is ``static`` or
``mit``, ``building`` a scenario's name or ``procedural`` (a room drawn for that still
alone). Stills of one building share its geometry and materials, only the viewpoint
differs, so a held-out still from a building that training also saw is no unseen scene.
"""

from __future__ import annotations

import re

PROCEDURAL = "procedural"
PURPOSES = ("static", "mit")
_NAME = re.compile(rf"^(?:{'|'.join(PURPOSES)})\d{{4}}_(?P<building>.+)$")


def still_name(purpose: str, index: int, building: str) -> str:
    """The name of simulated still ``index`` of ``purpose`` from ``building``."""
    return f"{purpose}{index:04d}_{building}"


def building_of(name: str) -> str:
    """The building a simulated still's name says it comes from (ValueError otherwise)."""
    match = _NAME.match(name)
    if match is None:
        raise ValueError(f"{name!r} is not a simulated still's name")
    return match.group("building")


def repeats_a_building(name: str) -> bool:
    """True for a simulated still of a scenario building (other stills share its geometry);
    False for a procedural still and for any still not named by the simulator."""
    match = _NAME.match(name)
    return match is not None and match.group("building") != PROCEDURAL
