"""Tuning storage from a config string: SQLite file, journal file (no server, several nodes),
RDB URL; two worker processes sharing one journal; seeded, recorded samplers."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError
from lightning_pipe.tuning import storage as st
from lightning_pipe.tuning import study as tuning

# A worker as a separate process: it sees the other worker only through the storage.
WORKER = textwrap.dedent("""
    import math, sys
    import numpy as np
    from lightning_pipe.tuning import study as tuning

    def fake_evaluate(weights, ctx, trial_number):
        wrmse = abs(math.log(weights.lambda_D)) + abs(math.log(weights.lambda_S / 0.1))
        return {"s": {"C": 1.0, "ATE": wrmse, "WRMSE": wrmse, "cost": wrmse, "mean_level": 0.5,
                      "power_norm": 0.6, "energy": 0.0}}

    tuning.evaluate_weights = fake_evaluate
    spec, name, worker, workers, trials, work = sys.argv[1:7]
    params = tuning.tuning_params({"trials": int(trials), "workers": int(workers),
                                   "startup_trials": 3})
    ctx = tuning.TrialContext([], np.linspace(0, 1, 3), {}, {}, {}, None, work, params)
    n = tuning.worker_share(int(trials), int(workers), int(worker))
    tuning.run_worker(spec, name, ctx, int(worker), n)
""")


def _fake_evaluate(weights, ctx, trial_number):
    wrmse = abs(math.log(weights.lambda_D)) + abs(math.log(weights.lambda_S / 0.1))
    return {"s": {"C": 1.0, "ATE": wrmse, "WRMSE": wrmse, "cost": wrmse, "mean_level": 0.5,
                  "power_norm": 0.6, "energy": 0.0}}


@pytest.mark.parametrize(("spec", "kind"), [
    ("results/tuning/study.sqlite", "sqlite"),
    ("study.db", "sqlite"),
    ("journal:results/tuning/study.journal", "journal"),
    ("journal:/shared/study.log", "journal"),
    ("/shared/lab/study.journal", "journal"),
    ("sqlite:////shared/study.sqlite", "rdb"),
    ("postgresql://optuna:${PGPASSWORD}@db.lab/optuna", "rdb"),
    ("mysql+pymysql://u:p@host/db", "rdb"),
])
def test_storage_kind(spec, kind):
    assert st.storage_kind(spec) == kind


@pytest.mark.parametrize("spec", ["", "  ", "journal:", "redis://host:6379", "ftp://x/y", 3])
def test_bad_storage_names_the_key(spec):
    with pytest.raises(ConfigError) as err:
        st.storage_kind(spec)
    assert err.value.key == "tuning.storage"


def test_env_vars_are_expanded_and_unset_ones_are_an_error(monkeypatch):
    monkeypatch.setenv("LP_TEST_PW", "s3cret")
    assert st.expand("postgresql://u:${LP_TEST_PW}@h/db") == "postgresql://u:s3cret@h/db"
    monkeypatch.delenv("LP_TEST_PW")
    with pytest.raises(ConfigError, match="LP_TEST_PW"):
        st.expand("postgresql://u:${LP_TEST_PW}@h/db")


def test_each_kind_opens_the_matching_optuna_storage(tmp_path):
    import optuna

    sqlite = st.open_storage(tmp_path / "a" / "study.sqlite")
    assert isinstance(sqlite, optuna.storages.RDBStorage)
    journal = st.open_storage(f"journal:{tmp_path / 'b' / 'study.journal'}")
    assert isinstance(journal, optuna.storages.JournalStorage)
    url = st.open_storage(f"sqlite:///{tmp_path / 'c.sqlite'}")
    assert isinstance(url, optuna.storages.RDBStorage)


def test_two_worker_processes_share_one_journal(tmp_path):
    """Two processes at once on one journal file: every trial lands once, both workers ran."""
    spec = f"journal:{tmp_path / 'shared' / 'study.journal'}"
    tuning.create_study(spec, "s")
    env = {**os.environ,
           "PYTHONPATH": os.pathsep.join([str(Path(tuning.__file__).parents[2]),
                                          os.environ.get("PYTHONPATH", "")])}
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, spec, "s", str(w), "2", "12",
                               str(tmp_path / f"work{w}")], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for w in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    import optuna

    study = optuna.load_study(study_name="s", storage=st.open_storage(spec))
    trials = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert sorted(t.number for t in trials) == list(range(12))
    assert sorted(t.user_attrs["worker"] for t in trials) == [0] * 6 + [1] * 6
    best = tuning.best_weights(spec, "s")
    assert best["trials_complete"] == 12
    assert best["objective"] == min(t.value for t in trials)


def test_one_worker_reruns_draw_the_same_trials(tmp_path, monkeypatch):
    """Seeded TPE: the same seed in a fresh journal gives the same parameters, trial by trial."""
    monkeypatch.setattr(tuning, "evaluate_weights", _fake_evaluate)
    params = tuning.tuning_params({"trials": 6, "workers": 1, "startup_trials": 2, "seed": 7})
    ctx = tuning.TrialContext([], np.linspace(0, 1, 3), {}, {}, {}, None, tmp_path, params)
    runs = []
    for run in ("one", "two"):
        spec = f"journal:{tmp_path / run / 'study.journal'}"
        tuning.create_study(spec, "s")
        tuning.run_worker(spec, "s", ctx, 0, 6)
        runs.append([t["lambda_D"] for t in tuning.best_weights(spec, "s")["trials"]])
    assert runs[0] == runs[1]


def test_tune_init_uses_config_storage_and_records_the_seeds(tmp_path):
    import optuna

    spec = f"journal:{tmp_path / 'study.journal'}"
    params = {"trials": 4, "workers": 2, "seed": 5, "storage": spec}
    out = tmp_path / "study.json"
    assert main(["tune-init", "--storage", str(tmp_path / "unused.sqlite"),
                 "--params", json.dumps(params), "--out", str(out)]) == 0
    info = json.loads(out.read_text())
    assert info["storage"] == spec and "storage" not in info["params"]
    assert not (tmp_path / "unused.sqlite").exists()
    attrs = optuna.load_study(study_name=info["study"],
                              storage=st.open_storage(spec)).user_attrs
    assert attrs["seed"] == 5 and attrs["worker_seeds"] == [5000, 5001]
    assert attrs["sampler"] == "TPESampler" and attrs["storage_kind"] == "journal"


def test_tune_init_without_config_storage_keeps_the_sqlite_default(tmp_path):
    out = tmp_path / "study.json"
    db = tmp_path / "study.sqlite"
    assert main(["tune-init", "--storage", str(db), "--params", "{}", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["storage"] == str(db) and db.is_file()


def test_tune_init_bad_storage_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "study.json"
    code = main(["tune-init", "--storage", "x.sqlite", "--params",
                 json.dumps({"storage": "redis://h"}), "--out", str(out)])
    assert code == 2 and not out.exists()
    assert "tuning.storage" in capsys.readouterr().err


def test_worker_seeds_are_distinct_across_studies():
    """A stability seed's workers never share a sampler with another seed's workers."""
    seeds = [st.worker_seed(seed, worker) for seed in range(6) for worker in range(8)]
    assert len(set(seeds)) == len(seeds)
    assert [st.worker_seed(0, w) for w in range(3)] == [0, 1, 2]
    with pytest.raises(ValueError, match="tuning.workers"):
        st.worker_seed(0, st.WORKER_SEED_STRIDE)


def test_a_stability_seed_draws_its_own_startup_trials():
    """seed + worker made seed 1's worker 0 repeat seed 0's worker 1 trial for trial."""
    import optuna

    def startup_draws(sampler_seed: int) -> list[float]:
        sampler = optuna.samplers.TPESampler(seed=sampler_seed, n_startup_trials=10)
        study = optuna.create_study(sampler=sampler)
        study.optimize(lambda t: t.suggest_float("x", 0.01, 10.0, log=True), n_trials=3)
        return [t.params["x"] for t in study.trials]

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    assert startup_draws(st.worker_seed(1, 0)) != startup_draws(st.worker_seed(0, 1))
