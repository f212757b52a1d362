"""Turn the config's storage string (``tuning.storage``) into an Optuna storage.

Tuning workers are separate jobs; on a cluster they run on different nodes, so the study must
live somewhere every node can reach. A SQLite file only works on one machine: its locks are
unreliable on network file systems. Three forms are accepted:

``results/tuning/study.sqlite`` (any plain path)
    a SQLite file: the single-machine default, unchanged.
``journal:results/tuning/study.journal`` (or any path ending ``.journal``)
    Optuna's append-only journal file (``JournalStorage`` + ``JournalFileBackend``). Its lock
    is a symlink (atomic on NFS too), so workers on several nodes can share it through the
    cluster's shared file system without a database server.
``postgresql://user:${PGPASSWORD}@host/db``, ``mysql+pymysql://...``, ``sqlite:///...``
    an RDB URL; ``${VAR}`` is expanded from the environment when the storage is opened, so a
    password never has to be written into the config or into the study file.

Reproducibility: every worker's TPE sampler is seeded (:func:`worker_seed`) and
:func:`record_sampler` writes the seeds into the study's user attributes, so the study itself
says how its trials were drawn. Workers that run concurrently still see each other's trials in
an order set by timing; with one worker (or workers run one after another) a rerun draws the
same parameters.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from lightning_pipe.errors import ConfigError

KEY = "tuning.storage"
JOURNAL_PREFIX = "journal:"
_URL = re.compile(r"^[a-z][a-z0-9+.-]*://", re.IGNORECASE)
_VAR = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}")
_RDB_SCHEMES = ("sqlite", "postgresql", "mysql", "mariadb", "oracle", "mssql")


def storage_kind(spec: str) -> str:
    """``"sqlite"``, ``"journal"`` or ``"rdb"``; a ConfigError names the key otherwise."""
    if not isinstance(spec, str) or not spec.strip():
        raise ConfigError(KEY, f"must be a non-empty string, got {spec!r}")
    if spec.startswith(JOURNAL_PREFIX) or (not _URL.match(spec) and spec.endswith(".journal")):
        if not _journal_path(spec):
            raise ConfigError(KEY, "journal: needs a file path, e.g. journal:results/tuning/study.journal")
        return "journal"
    if _URL.match(spec):
        scheme = spec.split("://", 1)[0].split("+", 1)[0].lower()
        if scheme not in _RDB_SCHEMES:
            raise ConfigError(KEY, f"unknown storage URL scheme {scheme!r} "
                                   f"(known: {', '.join(_RDB_SCHEMES)}, or journal:PATH)")
        return "rdb"
    return "sqlite"


def _journal_path(spec: str) -> str:
    return spec[len(JOURNAL_PREFIX):] if spec.startswith(JOURNAL_PREFIX) else spec


def expand(spec: str) -> str:
    """``${VAR}`` replaced from the environment; an unset variable is a ConfigError."""

    def value(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in os.environ:
            raise ConfigError(KEY, f"environment variable {name} is not set (used in the storage)")
        return os.environ[name]

    return _VAR.sub(value, spec)


def open_storage(spec: str | Path) -> Any:
    """The Optuna storage that ``spec`` names (see the module docstring for the forms).

    File-backed storages create their parent folder, so the first worker can open a fresh one.
    """
    import optuna

    spec = str(spec)
    kind = storage_kind(spec)
    if kind == "journal":
        from optuna.storages.journal import JournalFileBackend

        path = Path(expand(_journal_path(spec)))
        path.parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    if kind == "rdb":
        url = expand(spec)
        kwargs: dict[str, Any] = {}
        if url.lower().startswith("sqlite"):
            kwargs["engine_kwargs"] = {"connect_args": {"timeout": 120}}
        return optuna.storages.RDBStorage(url, **kwargs)
    path = Path(expand(spec))
    path.parent.mkdir(parents=True, exist_ok=True)
    # A generous lock timeout: concurrent workers on one machine wait instead of failing.
    return optuna.storages.RDBStorage(f"sqlite:///{path.resolve()}",
                                      engine_kwargs={"connect_args": {"timeout": 120}})


# Workers per study that get distinct TPE seeds from every other study's workers.
WORKER_SEED_STRIDE = 1000


def worker_seed(seed: int, worker: int) -> int:
    """The TPE seed of one worker: distinct across the workers of every study.

    The stability seeds (``tuning.stability_seeds``) are separate studies that must draw
    their own trials. ``seed + worker`` gave seed 1's worker 0 the sampler of seed 0's
    worker 1: in the paper-scale run its first five (random startup) trials were seed 0's
    trials 1, 2, 4, 7 and 9, weight for weight, and the SLAM cache served them from seed 0's
    runs, so the two seeds agreed by construction (the cache is keyed by the study's seed
    now, :func:`lightning_pipe.tuning.study.run_key`). ``seed·1000 + worker`` is one-to-one over
    (seed, worker) for fewer than 1000 workers, and leaves seed 0's workers at 0, 1, ….
    """
    if not 0 <= worker < WORKER_SEED_STRIDE:
        raise ValueError(f"tuning.workers: at most {WORKER_SEED_STRIDE} workers get distinct "
                         f"sampler seeds (worker {worker})")
    return seed * WORKER_SEED_STRIDE + worker


def record_sampler(spec: str, study_name: str, params: dict[str, Any]) -> dict[str, Any]:
    """Write how trials are drawn (sampler, seeds, storage kind) into the study's user attrs.

    Returns what was written. The storage string itself is recorded unexpanded, so a password
    passed as ``${VAR}`` never lands in the study.
    """
    import optuna

    attrs = {
        "sampler": "TPESampler",
        "seed": params["seed"],
        "worker_seeds": [worker_seed(params["seed"], w) for w in range(params["workers"])],
        "n_startup_trials": params["startup_trials"],
        "trials": params["trials"],
        "workers": params["workers"],
        "storage_kind": storage_kind(spec),
    }
    study = optuna.load_study(study_name=study_name, storage=open_storage(spec))
    for key, value in attrs.items():
        study.set_user_attr(key, value)
    return attrs
