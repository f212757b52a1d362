# SPDX-License-Identifier: GPL-3.0-or-later
"""Content hashes of files: what a cache, a checkpoint's provenance or a record names its
inputs by (a path can be rewritten in place, its content cannot change unseen)."""

from __future__ import annotations

import hashlib
from pathlib import Path


def file_sha256(path: str | Path, block: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes, read in blocks (memory stays at one block)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(block):
            digest.update(chunk)
    return digest.hexdigest()
