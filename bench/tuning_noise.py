# SPDX-License-Identifier: GPL-3.0-or-later
"""How much of the tuned argmin is SLAM luck? The same trials judged by the log and the linear
cost, with the trials' own SLAM repeats resampled.

A finished study stores, per trial and training sequence, every SLAM run's WRMSE and tracked
fraction (``run_metrics``) and the normalised power. For each cost scale this recomputes
every trial's objective, then draws ``--draws`` bootstrap resamples of each (trial, sequence)'s
runs and records which trial wins each resample. It prints, side by side per scale:

- the trial the full data picks, and how often a resample picks the same one;
- the noise-to-gap ratio: the bootstrap sd of the winner's objective over its lead on the
  runner-up (above 1: the order of the two is SLAM luck);
- the share of resample winners' mean light (how far the chosen light moves with the luck).

Only training sequences take part in a study, so nothing here looks at evaluation data.
Run it in a finished main job's directory:

    .venv/bin/python bench/tuning_noise.py --study results/tuning/seed0/study.json
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.tuning.study import RUN_AGGREGATES, objective_value, run_cost, tuning_params


def trial_objective(seqs: Mapping[str, Mapping[str, Any]], params: Mapping[str, Any],
                    scale: str, pick: Mapping[str, Sequence[int]] | None = None) -> float:
    """A trial's objective under ``scale`` from its stored runs (``pick``: run indices per
    sequence, for a resample; all runs by default), the runs aggregated as the study did
    (``tuning.run_aggregate``)."""
    costs, power = [], []
    for name in sorted(seqs):
        runs = seqs[name]["run_metrics"]
        chosen = [runs[i] for i in pick[name]] if pick is not None else runs
        costs.append(RUN_AGGREGATES[params["run_aggregate"]](
            [run_cost(r["WRMSE"], r["tracked_fraction"], params["wrmse_cap"],
                      params["lost_weight"], scale) for r in chosen]))
        power.append(float(seqs[name]["power_norm"]))
    return objective_value(costs, power, params["power_weight"])


def selection_noise(trials: Sequence[Mapping[str, Any]], params: Mapping[str, Any], scale: str,
                    draws: int, seed: int) -> dict[str, Any]:
    """The winner under ``scale``, how often resampled repeats keep it, and its lead's noise."""
    rng = np.random.default_rng(seed)
    values = np.array([trial_objective(t["sequences"], params, scale) for t in trials])
    order = np.argsort(values, kind="stable")
    winner = int(order[0])
    boot = np.empty((draws, len(trials)))
    for d in range(draws):
        for j, t in enumerate(trials):
            pick = {n: rng.integers(0, len(s["run_metrics"]), len(s["run_metrics"])).tolist()
                    for n, s in t["sequences"].items()}
            boot[d, j] = trial_objective(t["sequences"], params, scale, pick)
    winners = boot.argmin(axis=1)
    lead = float(values[order[1]] - values[winner]) if len(trials) > 1 else float("nan")
    levels = np.array([np.mean([s["mean_level"] for s in t["sequences"].values()])
                       for t in trials])
    return {"scale": scale, "winner_trial": int(trials[winner]["number"]),
            "winner_value": float(values[winner]), "lead_on_runner_up": lead,
            "winner_boot_sd": float(boot[:, winner].std(ddof=1)) if draws > 1 else float("nan"),
            "noise_to_gap": float(boot[:, winner].std(ddof=1) / lead) if lead > 0 else
            float("inf"),
            "same_winner_share": float(np.mean(winners == winner)),
            "winner_mean_level": float(levels[winner]),
            "resample_winner_level_range": [float(levels[winners].min()),
                                            float(levels[winners].max())]}


def load_trials(study_file: Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Completed trials with stored runs, and the study's tuning params."""
    import optuna

    from lightning_pipe.tuning.storage import open_storage

    info = json.loads(study_file.read_text())
    study = optuna.load_study(study_name=info["study"], storage=open_storage(info["storage"]))
    trials = [{"number": t.number, "sequences": t.user_attrs["sequences"]}
              for t in study.trials
              if t.state == optuna.trial.TrialState.COMPLETE and t.user_attrs.get("sequences")
              and all("run_metrics" in s for s in t.user_attrs["sequences"].values())]
    return trials, tuning_params({k: v for k, v in info["params"].items()})


def study_or_given(given: float | None, scale: str, params: dict[str, Any],
                   fallback: float) -> float:
    """The power_weight to score ``scale`` with: the one asked for, else the study's own when
    the study used that scale (so its own winner is recomputed exactly), else ``fallback``."""
    if given is not None:
        return given
    return float(params["power_weight"]) if params["cost_scale"] == scale else fallback


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, required=True, help="results/tuning/seed0/study.json")
    ap.add_argument("--draws", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--linear-power-weight", type=float,
                    help="power_weight of the linear cost (default: the study's own if it "
                         "used the linear cost, else 0.1)")
    ap.add_argument("--log-power-weight", type=float,
                    help="power_weight of the log cost (default: the study's own if it used "
                         "the log cost, else 0.5)")
    ap.add_argument("--out", type=Path, help="also write the rows as JSON")
    args = ap.parse_args()
    trials, params = load_trials(args.study)
    if len(trials) < 2:
        print(f"{args.study}: fewer than 2 trials with stored runs", file=sys.stderr)
        return 2
    weights = {scale: study_or_given(given, scale, params, fallback)
               for scale, given, fallback in (("log", args.log_power_weight, 0.5),
                                              ("linear", args.linear_power_weight, 0.1))}
    rows = [selection_noise(trials, {**params, "power_weight": weight}, scale, args.draws,
                            args.seed)
            for scale, weight in weights.items()]
    print(f"{len(trials)} trials, {args.draws} bootstrap draws of each trial's SLAM repeats; "
          f"study's own cost: {params['cost_scale']}, power_weight {params['power_weight']}")
    print(f"{'scale':7s} {'winner':>6s} {'value':>8s} {'lead':>8s} {'boot sd':>8s} "
          f"{'sd/lead':>8s} {'same':>6s} {'light':>6s} {'resample light range':>22s}")
    for r in rows:
        lo, hi = r["resample_winner_level_range"]
        print(f"{r['scale']:7s} {r['winner_trial']:6d} {r['winner_value']:8.3f} "
              f"{r['lead_on_runner_up']:8.3f} {r['winner_boot_sd']:8.3f} "
              f"{r['noise_to_gap']:8.2f} {r['same_winner_share']:6.2f} "
              f"{r['winner_mean_level']:6.2f} {lo:10.2f} – {hi:.2f}")
    print(f"power_weight: log {weights['log']}, linear {weights['linear']}; "
          "'same': share of resamples whose winner is the full data's")
    if args.out:
        args.out.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
