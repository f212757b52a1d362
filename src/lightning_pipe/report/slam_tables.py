"""The paper's SLAM tables from condition files (``results/eval/…/{cond}.json``).

Table II (oracle vs the fixed baselines, per offline sequence), the same comparison on real
captures only (``oracle_captured``), the level sweep with the feedback controller and the
real captures, and Table III (online closed-loop runs).
Every cell is the median over repeats; the spread (min–max) is shown beside it. Each verdict
that compares medians has a twin that asks the repeats too: a one-sided permutation test of
the run-pair share against every baseline (``permutation_p_value``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lightning_pipe.evaluation.aggregate import read_condition
from lightning_pipe.tables import write_table


def _median(cond: Mapping[str, Any], key: str) -> float:
    value = cond["summary"][key]["median"]
    if value is None:
        return math.inf if key == "WRMSE" else math.nan
    return float(value)


def _cell(cond: Mapping[str, Any] | None, key: str, digits: int) -> str:
    """``median [min–max]`` over repeats; ``∞`` for a lost track, ``–`` if not run.

    A metric that some repeats leave undefined (ATE of a run with no usable trajectory,
    where C counts 0 and WRMSE ∞) says over how many runs its median is, ``(1/3)``: the
    cells of one row are otherwise medians over different runs."""
    if cond is None or key not in cond["summary"]:
        return "–"
    s = cond["summary"][key]

    def fmt(v: float | None) -> str:
        if v is None:
            return "∞" if key == "WRMSE" else "n/a"
        return "∞" if math.isinf(v) else f"{v:.{digits}f}"

    undefined = int(s.get("n_undefined", 0))
    of = f" ({s['n']}/{s['n'] + undefined})" if undefined and s["n"] else ""
    if s["n"] + undefined <= 1 or s["min"] == s["max"]:
        return fmt(s["median"]) + of
    return f"{fmt(s['median'])} [{fmt(s['min'])}–{fmt(s['max'])}]{of}"


def load_conditions(eval_dir: str | Path, names: Sequence[str], conditions: Sequence[str]
                    ) -> dict[str, dict[str, dict[str, Any]]]:
    """{name: {condition: condition dict}} for the files that exist."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name in names:
        out[name] = {}
        for cond in conditions:
            path = Path(eval_dir) / name / f"{cond}.json"
            if path.is_file():
                out[name][cond] = read_condition(path)
    return out


def beats_all(conds: Mapping[str, Mapping[str, Any]], candidate: str,
              baselines: Sequence[str]) -> bool | None:
    """Whether ``candidate``'s median WRMSE is below every baseline's (None: one is missing)."""
    if not all(c in conds for c in (candidate, *baselines)):
        return None
    w = _median(conds[candidate], "WRMSE")
    return all(w < _median(conds[b], "WRMSE") for b in baselines)


def beats_both(conds: Mapping[str, Mapping[str, Any]], candidate: str,
               low: str = "const000", high: str = "const100") -> bool | None:
    """Whether ``candidate``'s median WRMSE is below both fixed baselines' (None: missing)."""
    return beats_all(conds, candidate, (low, high))


def _verdict(value: bool | None) -> str:
    return {True: "yes", False: "no", None: "–"}[value]


def run_wrmse(cond: Mapping[str, Any]) -> list[float]:
    """Each repeat's WRMSE (+inf for a run with no usable trajectory)."""
    return [math.inf if r.get("WRMSE") is None else float(r["WRMSE"]) for r in cond["runs"]]


def share_better(candidate: Sequence[float], baseline: Sequence[float]) -> float:
    """Share of (candidate run, baseline run) pairs in which the candidate's value is lower.

    Ties count one half. It is the common-language effect size behind the Mann–Whitney U
    test (U / (n·m)): 1 means every candidate run beat every baseline run, 0.5 a coin flip.
    It tells a real difference from one the repeat spread makes, which a comparison of
    medians cannot (OIS near 100 % light differs from the 100 % baseline by less than the
    repeats spread).
    """
    if not candidate or not baseline:
        raise ValueError("share_better needs at least one value on each side")
    wins = sum((a < b) + 0.5 * (a == b) for a in candidate for b in baseline)
    return float(wins) / (len(candidate) * len(baseline))


# The one-sided level at which a run-pair share counts as a difference, not the repeat spread.
SIGNIFICANCE = 0.05
# Splits of the pooled runs enumerated exactly up to this many; beyond, a seeded sample.
EXACT_SPLITS = 20_000


def permutation_p_value(candidate: Sequence[float], baseline: Sequence[float],
                        seed: int = 0) -> float:
    """One-sided permutation p-value of ``share_better(candidate, baseline)``.

    If both conditions' runs came from one distribution, every split of the pooled runs
    into groups of the two sizes is equally likely; the p-value is the share of splits that
    give the candidate a run-pair share at least as high as the one observed (the exact
    Mann–Whitney test, with ties and lost runs, +inf, counted as ``share_better`` counts
    them). With 5 runs a side the smallest possible value is 1/252; with one run a side it
    is 1/2, so a single repeat can never show a difference.
    """
    if not candidate or not baseline:
        raise ValueError("permutation_p_value needs at least one value on each side")
    pooled = np.asarray([*candidate, *baseline], dtype=float)
    n, total = len(candidate), len(pooled)
    # wins[i, j]: what run i scores against run j (1 lower, 1/2 tied, 0 higher)
    wins = (pooled[:, None] < pooled[None, :]) + 0.5 * (pooled[:, None] == pooled[None, :])
    row_sums = wins.sum(axis=1)

    def score(members: np.ndarray) -> np.ndarray:
        """Candidate-against-baseline wins of each split (rows of member indices)."""
        inner = wins[members[:, :, None], members[:, None, :]].sum(axis=(1, 2))
        return row_sums[members].sum(axis=1) - inner

    observed = score(np.arange(n)[None, :])[0]
    if math.comb(total, n) <= EXACT_SPLITS:
        splits = np.asarray(list(itertools.combinations(range(total), n)), dtype=np.intp)
    else:
        rng = np.random.default_rng(seed)
        splits = np.argsort(rng.random((EXACT_SPLITS, total)), axis=1)[:, :n]
        # a sampled test counts the observed split among its draws (never p = 0)
        at_least = int(np.count_nonzero(score(splits) >= observed - 1e-9))
        return (at_least + 1) / (EXACT_SPLITS + 1)
    return float(np.mean(score(splits) >= observed - 1e-9))


def _significant_verdict(conds: Mapping[str, Mapping[str, Any]], candidate: str,
                         baselines: Sequence[str], key: str = "WRMSE") -> str:
    """``yes`` if the candidate is better than every baseline at ``SIGNIFICANCE`` (one-sided
    permutation test of the run-pair share against each), ``no`` if not, ``–`` if one is
    missing, ``n/a`` if the repeats are too few for any p-value below ``SIGNIFICANCE``
    (3 runs a side reach 1/20 at best: ``no`` there would read as a measured lack of
    difference). Lower WRMSE is better; for ``key`` C, higher."""
    if not all(c in conds for c in (candidate, *baselines)):
        return "–"
    n = len(_lower_is_better(conds[candidate], key))
    if any(1 / math.comb(n + len(_lower_is_better(conds[b], key)), n) >= SIGNIFICANCE
           for b in baselines):
        return "n/a"
    return _verdict(all(
        permutation_p_value(_lower_is_better(conds[candidate], key),
                            _lower_is_better(conds[b], key)) < SIGNIFICANCE
        for b in baselines))


def _lower_is_better(cond: Mapping[str, Any], key: str) -> list[float]:
    """Each repeat's WRMSE, or (``key`` C) its negated completion: lower is better for both."""
    if key == "C":
        return [-c for c in run_completion(cond)]
    return run_wrmse(cond)


def run_completion(cond: Mapping[str, Any]) -> list[float]:
    """Each repeat's C (0 for a run with no usable trajectory)."""
    return [0.0 if r.get("C") is None else float(r["C"]) for r in cond["runs"]]


def _share_cell(conds: Mapping[str, Mapping[str, Any]], candidate: str, baseline: str,
                key: str = "WRMSE") -> str:
    """Run-pair share in which ``candidate`` is better: lower WRMSE, or (``key`` C) higher C."""
    if candidate not in conds or baseline not in conds:
        return "–"
    share = share_better(_lower_is_better(conds[candidate], key),
                         _lower_is_better(conds[baseline], key))
    return f"{100.0 * share:.0f} %"


def oracle_table(conds: Mapping[str, Mapping[str, Mapping[str, Any]]],
                 roles: Mapping[str, str], with_ilc: bool) -> pd.DataFrame:
    """Table II: per sequence, 0 % / OIS / 100 % (C, WRMSE), OIS light and power (+ ILC)."""
    rows = []
    for seq, c in conds.items():
        row = {"Sequence": seq, "Role": roles.get(seq, "")}
        for label, name in (("0%", "const000"), ("OIS", "oracle"), ("100%", "const100")):
            row[f"{label} C"] = _cell(c.get(name), "C", 2)
            row[f"{label} WRMSE"] = _cell(c.get(name), "WRMSE", 3)
            row[f"{label} tracked"] = _cell(c.get(name), "tracked_fraction", 2)
        if with_ilc:
            row["ILC C"] = _cell(c.get("ilc"), "C", 2)
            row["ILC WRMSE"] = _cell(c.get("ilc"), "WRMSE", 3)
        # The oracle's schedule replayed on the real (virtual) camera, not relit.
        row["OIS (captured) C"] = _cell(c.get("captured_oracle"), "C", 2)
        row["OIS (captured) WRMSE"] = _cell(c.get("captured_oracle"), "WRMSE", 3)
        oracle = c.get("oracle")
        row["OIS light μ (%)"] = f"{oracle['light_mean_percent']:.0f}" if oracle else "–"
        row["OIS power P (W)"] = f"{oracle['power_w']:.1f}" if oracle else "–"
        row["OIS beats both"] = _verdict(beats_both(c, "oracle"))
        row[f"OIS beats both (p < {SIGNIFICANCE:g})"] = _significant_verdict(
            c, "oracle", ("const000", "const100"))
        row["OIS < 0% (run pairs)"] = _share_cell(c, "oracle", "const000")
        row["OIS < 100% (run pairs)"] = _share_cell(c, "oracle", "const100")
        rows.append(row)
    return pd.DataFrame(rows)


# Table II's comparison made again on real captures only: the fixed levels recorded by the
# camera (the reference runs and the sequence's own recording at its capture level) against
# the oracle's schedule re-recorded by the camera. No frame here went through CLID.
CAPTURED_CONDITIONS = (("0%", "real000"), ("capture level", "recording"),
                       ("OIS", "captured_oracle"), ("100%", "real100"))


def captured_table(conds: Mapping[str, Mapping[str, Mapping[str, Any]]],
                   roles: Mapping[str, str]) -> pd.DataFrame:
    """Table II on real captures: 0 % / capture level / OIS / 100 %, all recorded, no relighting.

    It tells whether the oracle's win over the relit baselines holds where none of the four
    conditions went through CLID (relit frames lose accuracy with their distance from the
    capture level, so relit fixed levels far from it are handicapped).
    """
    rows = []
    for seq, c in conds.items():
        row: dict[str, Any] = {"Sequence": seq, "Role": roles.get(seq, "")}
        for label, name in CAPTURED_CONDITIONS:
            row[f"{label} C"] = _cell(c.get(name), "C", 2)
            row[f"{label} WRMSE"] = _cell(c.get(name), "WRMSE", 3)
            row[f"{label} tracked"] = _cell(c.get(name), "tracked_fraction", 2)
        recording, oracle = c.get("recording"), c.get("captured_oracle")
        row["capture level (%)"] = f"{recording['light_mean_percent']:.0f}" if recording else "–"
        row["OIS light μ (%)"] = f"{oracle['light_mean_percent']:.0f}" if oracle else "–"
        row["OIS beats both"] = _verdict(beats_both(c, "captured_oracle", "real000", "real100"))
        row[f"OIS beats both (p < {SIGNIFICANCE:g})"] = _significant_verdict(
            c, "captured_oracle", ("real000", "real100"))
        row["OIS beats capture level"] = _verdict(beats_all(c, "captured_oracle", ["recording"]))
        for label, name in CAPTURED_CONDITIONS:
            if name != "captured_oracle":
                row[f"OIS < {label} (run pairs)"] = _share_cell(c, "captured_oracle", name)
        rows.append(row)
    return pd.DataFrame(rows)


def sweep_table(conds: Mapping[str, Mapping[str, Mapping[str, Any]]],
                conditions: Sequence[str]) -> pd.DataFrame:
    """Every condition of every sequence: C, ATE, WRMSE, light and power, with spreads."""
    rows = []
    for seq, c in conds.items():
        for name in conditions:
            cond = c.get(name)
            if cond is None:
                continue
            rows.append({"Sequence": seq, "Schedule": name,
                         "C": _cell(cond, "C", 2), "ATE (m)": _cell(cond, "ATE", 3),
                         "WRMSE": _cell(cond, "WRMSE", 3),
                         "Tracked": _cell(cond, "tracked_fraction", 2),
                         "ATE per map (m)": _cell(cond, "ATE_per_map", 3),
                         "Light μ (%)": f"{cond['light_mean_percent']:.0f}",
                         "Power P (W)": f"{cond['power_w']:.1f}",
                         "Runs": len(cond["runs"]), "Failed runs": cond["runs_failed"],
                         "Unusable runs": cond.get("runs_unusable", 0)})
    return pd.DataFrame(rows)


def best_fixed_level(conds: Mapping[str, Mapping[str, Mapping[str, Any]]],
                     constants: Sequence[str]) -> pd.DataFrame:
    """Is there one best fixed level? Mean rank of each constant level's WRMSE over sequences.

    Tied medians share their average rank (two levels that both lost the map, WRMSE ∞, are
    equally bad: ranking them by name would make ``const000`` the better one), and a level is
    "best on" a sequence where its median is the lowest and finite (each of tied bests counts)."""
    rows = []
    for seq, c in conds.items():
        present = [n for n in constants if n in c]
        if not present:
            continue
        medians = pd.Series({n: _median(c[n], "WRMSE") for n in present}, dtype=float)
        ranks = medians.rank(method="average")
        lowest = medians.min()
        for name in present:
            rows.append({"Sequence": seq, "Schedule": name, "rank": float(ranks[name]),
                         "best": bool(np.isfinite(lowest) and medians[name] == lowest)})
    if not rows:
        return pd.DataFrame(columns=["Schedule", "mean rank", "best on"])
    df = pd.DataFrame(rows)
    summary = df.groupby("Schedule")["rank"].mean().rename("mean rank").reset_index()
    best = df[df["best"]].groupby("Schedule").size().rename("best on")
    summary = summary.merge(best, on="Schedule", how="left").fillna({"best on": 0})
    summary["best on"] = summary["best on"].astype(int)
    return summary.sort_values(["mean rank", "Schedule"]).reset_index(drop=True)


def online_table(conds: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> pd.DataFrame:
    """Table III: per online run, 0 % / ILC / 100 % (C, WRMSE), ILC light and power.

    The verdict compares medians; beside it, the share of (ILC run, baseline run) pairs in
    which ILC tracks further (ties half), because at the tracker's ceiling (C ≈ 0.99) a
    median difference of 0.001 is the repeat spread, not a result.
    """
    rows = []
    for run, c in conds.items():
        row = {"Run": run}
        for label, name in (("0%", "fixed000"), ("ILC", "ilc"), ("100%", "fixed100")):
            row[f"{label} C"] = _cell(c.get(name), "C", 2)
            row[f"{label} WRMSE"] = _cell(c.get(name), "WRMSE", 3)
            row[f"{label} tracked"] = _cell(c.get(name), "tracked_fraction", 2)
        ilc = c.get("ilc")
        row["ILC light μ (%)"] = f"{ilc['light_mean_percent']:.1f}" if ilc else "–"
        row["ILC power P (W)"] = f"{ilc['power_w']:.2f}" if ilc else "–"
        if all(n in c for n in ("ilc", "fixed000", "fixed100")):
            ilc_c = _median(c["ilc"], "C")
            row["ILC tracks further than both"] = "yes" if (
                ilc_c > _median(c["fixed000"], "C") and ilc_c > _median(c["fixed100"], "C")
            ) else "no"
        else:  # a condition missing: no verdict (a NaN cell would break the table's writer)
            row["ILC tracks further than both"] = "–"
        row[f"ILC tracks further than both (p < {SIGNIFICANCE:g})"] = _significant_verdict(
            c, "ilc", ("fixed000", "fixed100"), key="C")
        for label, name in (("0%", "fixed000"), ("100%", "fixed100")):
            row[f"ILC C > {label} (run pairs)"] = _share_cell(c, "ilc", name, key="C")
        rows.append(row)
    return pd.DataFrame(rows)


def write_slam_tables(eval_dir: str | Path, out_dir: str | Path, sequences: Sequence[str],
                      roles: Mapping[str, str], conditions: Sequence[str],
                      with_ilc: bool) -> list[Path]:
    conds = load_conditions(eval_dir, sequences, conditions)
    out_dir = Path(out_dir)
    paths = write_table(oracle_table(conds, roles, with_ilc), out_dir / "oracle",
                        "Oracle-derived optimal intensity schedule (OIS): SLAM performance "
                        "(median [min–max] over repeats). C, WRMSE: one alignment of the "
                        "whole estimate (stereo SE(3), evo_ape -va -a; mono Sim(3), -va -as), "
                        "C from its path length; tracked: fraction of frames in sustained "
                        "tracking (tells lost tracking from lost scale); run pairs: share of "
                        "(OIS run, baseline run) pairs in which OIS has the lower WRMSE (ties "
                        "count half; 50 % is a coin flip); "
                        f"p < {SIGNIFICANCE:g}: OIS's share against "
                        "each baseline passes a one-sided permutation test")
    paths += write_table(captured_table(conds, roles), out_dir / "oracle_captured",
                         "OIS against the fixed levels on real captures only (the virtual "
                         "camera re-records the oracle's schedule; 0 % and 100 % are the "
                         "reference recordings, 'capture level' the sequence's own "
                         "recording): median [min–max] over repeats, no frame relit; "
                         f"p < {SIGNIFICANCE:g}: "
                         "OIS's run-pair share against each baseline passes a one-sided "
                         "permutation test")
    paths += write_table(sweep_table(conds, conditions), out_dir / "oracle_sweep",
                         "Every schedule: constant levels, brightness feedback, oracle, ILC, "
                         "and the real captures (reference recordings, the sequence's own "
                         "recording, the replayed schedules)")
    constants = [c for c in conditions if c.startswith("const")]
    paths += write_table(best_fixed_level(conds, constants), out_dir / "best_fixed_level",
                         "Is there a best fixed level? Mean WRMSE rank over sequences",
                         float_format="{:.2f}")
    return paths


def write_online_table(eval_dir: str | Path, out_dir: str | Path, runs: Sequence[str]
                       ) -> list[Path]:
    conds = load_conditions(eval_dir, runs, ("fixed000", "ilc", "fixed100"))
    return write_table(online_table(conds), Path(out_dir) / "online",
                       "Active illumination control with ILC, online in the virtual robot "
                       "(median [min–max] over repeats); run pairs: share of (ILC run, "
                       "baseline run) pairs in which ILC has the higher C (ties count half; "
                       "50 % is a coin flip); "
                       f"p < {SIGNIFICANCE:g}: ILC's share against each baseline "
                       "passes a one-sided permutation test")


def imitation_table(evals: Sequence[str | Path], roles: Mapping[str, str]) -> pd.DataFrame:
    """How well ILC imitates the oracle, per sequence (offline replay on relit frames)."""
    import json

    from lightning_pipe.errors import InputError

    rows = []
    for path in evals:
        path = Path(path)
        try:
            report = json.loads(path.read_text())
            agreement, light = report["agreement"], report["light"]
            rows.append({"Sequence": path.stem, "Role": roles.get(path.stem, ""),
                         "Accuracy": float(agreement["accuracy"]),
                         "Mean |k − k*|": float(agreement["mean_abs_level_error"]),
                         "ILC light μ (%)": float(light["policy"]["mean_light_percent"]),
                         "Oracle light μ (%)": float(light["oracle"]["mean_light_percent"]),
                         "Energy ratio": float(report["energy"]["ratio"])})
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(path, f"not a policy evaluation report ({exc})") from exc
    return pd.DataFrame(rows)


def write_imitation_table(evals: Sequence[str | Path], roles: Mapping[str, str],
                          out_dir: str | Path) -> list[Path]:
    return write_table(imitation_table(evals, roles), Path(out_dir) / "ilc_imitation",
                       "ILC against the oracle, offline on every sequence: accuracy of the "
                       "chosen level, mean level error (fraction of full light), light used, "
                       "and energy ratio E(ILC)/E(oracle)")
