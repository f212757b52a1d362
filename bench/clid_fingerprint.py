# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: where two machines part on CLID — a fingerprint of each step of its chain.

Table I moved by 1.5 dB between machines of the same kind with the same code (26.18 dB at
80caa01 against 26.60 at 9a910fa), while training on one machine is bit-reproducible
(``docs/clid.md``). The chain is stills → ingest → pre-training → fine-tuning → Table I;
this script writes, for a finished main job, the machine (CPU model and vector extensions,
torch's CPU capability, library versions) and a SHA-256 of each step's output *data*: the
still trees file by file, the ingest tables' data without their metadata (which records
times), the checkpoints' tensors without the pickle around them. Run it in two jobs on two
machines and compare: the first digest that differs is where they part.

    .venv/bin/python bench/clid_fingerprint.py --job /tmp/mjP --out /tmp/fp_here.json
    .venv/bin/python bench/clid_fingerprint.py --compare /tmp/fp_here.json /tmp/fp_there.json
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

# The chain in the order its steps run; each entry: (step, path relative to the job).
CHAIN = (
    ("stills", "data/static"),
    ("mit pairs", "data/mit"),
    ("ingested stills", "results/ingest/static.parquet"),
    ("ingested mit pairs", "results/ingest/mit.parquet"),
    ("pre-trained checkpoint", "results/clid/pretrained.pt"),
    ("fine-tuned checkpoint", "results/clid/model.pt"),
)


def tree_digest(root: Path) -> str:
    """SHA-256 over a directory's files: sorted relative paths and their bytes."""
    sha = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        sha.update(str(path.relative_to(root)).encode())
        with path.open("rb") as handle:
            while block := handle.read(8 << 20):
                sha.update(block)
    return sha.hexdigest()


def table_digest(path: Path) -> str:
    """SHA-256 of a Parquet table's data (Arrow IPC of the columns), metadata left out."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path).replace_schema_metadata(None)
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table, max_chunksize=1 << 16)
    return hashlib.sha256(sink.getvalue().to_pybytes()).hexdigest()


def checkpoint_digest(path: Path) -> str:
    """SHA-256 of a checkpoint's tensors (names, shapes, bytes), in sorted order."""
    import torch

    blob = torch.load(path, map_location="cpu", weights_only=False)
    sha = hashlib.sha256()

    def visit(prefix: str, value: Any) -> None:
        if isinstance(value, torch.Tensor):
            sha.update(f"{prefix}{tuple(value.shape)}{value.dtype}".encode())
            sha.update(value.detach().contiguous().cpu().numpy().tobytes())
        elif isinstance(value, dict):
            for key in sorted(value, key=str):
                visit(f"{prefix}/{key}", value[key])

    visit("", blob)
    return sha.hexdigest()


def step_digest(path: Path) -> str | None:
    if not path.exists():
        return None
    if path.is_dir():
        return tree_digest(path)
    if path.suffix == ".parquet":
        return table_digest(path)
    if path.suffix == ".pt":
        return checkpoint_digest(path)
    raise ValueError(f"{path}: no digest for this kind of file")


def machine() -> dict[str, Any]:
    import numpy as np
    import torch

    flags: set[str] = set()
    model = platform.processor()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
    return {
        "cpu": model, "cores": os.cpu_count(),
        "avx2": "avx2" in flags, "avx512f": "avx512f" in flags,
        "torch": torch.__version__, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy": np.__version__, "python": platform.python_version(),
    }


def table_one(job: Path) -> dict[str, str] | None:
    """Table I's overall CLID row (PSNR, SSIM against the noisy capture)."""
    path = job / "results/tables/relighting.csv"
    if not path.is_file():
        return None
    with path.open() as handle:
        for row in csv.DictReader(handle):
            if row["method"] == "CLID" and row["transition"] == "All":
                return {"psnr_db": row["psnr_db"], "ssim": row["ssim"]}
    return None


def fingerprint(job: Path) -> dict[str, Any]:
    return {"job": str(job), "machine": machine(), "table_one": table_one(job),
            "chain": [{"step": step, "path": rel, "sha256": step_digest(job / rel)}
                      for step, rel in CHAIN]}


def compare(a: dict[str, Any], b: dict[str, Any]) -> str:
    """The first step of the chain whose digests differ, or that they agree throughout."""
    for sa, sb in zip(a["chain"], b["chain"], strict=True):
        if sa["sha256"] != sb["sha256"]:
            return f"they part at '{sa['step']}' ({sa['path']})"
    return "every step of the chain is identical"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--job", type=Path, help="a finished main job's directory")
    ap.add_argument("--out", type=Path, help="write the fingerprint as JSON here")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("A", "B"),
                    help="two fingerprints written by --out")
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.loads(p.read_text()) for p in args.compare)
        for label, fp in (("A", a), ("B", b)):
            print(f"{label}: {fp['machine']['cpu']}, {fp['machine']['torch_cpu_capability']}, "
                  f"Table I {fp['table_one']}")
        print(compare(a, b))
        return 0
    if args.job is None:
        ap.error("give --job (or --compare A B)")
    fp = fingerprint(args.job)
    print(json.dumps(fp, indent=2))
    if args.out:
        args.out.write_text(json.dumps(fp, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
