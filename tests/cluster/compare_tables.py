"""Compare the tables of a local run and a cluster run of the same config (run_slurm.sh).

Every table must exist in both runs with the same columns and the same row keys. Values are
compared only where they are deterministic:

* ``relighting.csv`` and ``relighting_sequences.csv``, every value, text-exact: simulator,
  ingest, seeded CLID training (explicit thread count) and relighting involve no SLAM run.
* ``oracle_sweep.csv``, the light and power columns of the constant-level rows (``const*``,
  ``real*``): fixed schedules through the power model.

Everything else comes from ORB-SLAM3 runs (C, ATE, WRMSE, ranks, the tuned weights and so the
oracle and ILC schedules), which are not deterministic across runs (threads, CPU load), so
two local runs differ there too.

Usage: compare_tables.py LOCAL_TABLES CLUSTER_TABLES   (exit 1 and one line per difference)
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

EXACT = ("relighting.csv", "relighting_sequences.csv")
KEYS = {"oracle.csv": ["Sequence"], "oracle_sweep.csv": ["Sequence", "Schedule"],
        "best_fixed_level.csv": ["Schedule"], "online.csv": ["Run"],
        "relighting.csv": ["method", "transition"],
        "relighting_sequences.csv": ["sequence", "reference", "method"]}
SWEEP_FIXED = ["Light μ (%)", "Power P (W)"]


def compare(local: Path, cluster: Path) -> list[str]:
    problems: list[str] = []
    names = sorted(p.name for p in local.glob("*.csv"))
    other = sorted(p.name for p in cluster.glob("*.csv"))
    if not names:
        return [f"{local}: no tables"]
    if names != other:
        problems.append(f"table files differ: {names} vs {other}")
    for name in sorted(set(names) & set(other)):
        a = pd.read_csv(local / name, dtype=str, keep_default_na=False)
        b = pd.read_csv(cluster / name, dtype=str, keep_default_na=False)
        if list(a.columns) != list(b.columns):
            problems.append(f"{name}: columns differ")
            continue
        keys = KEYS.get(name, [])
        if len(a) != len(b) or (keys and not a[keys].equals(b[keys])):
            problems.append(f"{name}: rows differ")
            continue
        if name in EXACT:
            cols = list(a.columns)
        elif name == "oracle_sweep.csv":
            fixed = a["Schedule"].str.match(r"^(const|real)\d{3}$")
            a, b = a[fixed], b[fixed]
            cols = SWEEP_FIXED
        else:
            continue
        for col in cols:
            diff = a[col].to_numpy() != b[col].to_numpy()
            if diff.any():
                i = int(diff.argmax())
                problems.append(f"{name}: column {col!r} differs, e.g. row {i}: "
                                f"{a[col].iloc[i]} vs {b[col].iloc[i]}")
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    problems = compare(Path(argv[0]), Path(argv[1]))
    for p in problems:
        print(p, file=sys.stderr)
    if not problems:
        print("tables equal: relighting.csv, relighting_sequences.csv (every value), "
              "oracle_sweep.csv (light/power of fixed levels); all tables same shape and keys")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
