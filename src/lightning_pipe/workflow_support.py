"""Pure helpers the Snakemake workflow imports: config checks beyond the JSON schema,
per-sequence settings, recording names, and the code version of a stage.

Snakemake reruns a job when its params change, but not when code inside an imported package
changes; each rule therefore carries ``code_version(<stage>)`` as a param: a hash of the files
the stage really imports (read from the source, :mod:`lightning_pipe.import_graph`), so that
touching a module reruns exactly the stages that import it.
"""

from __future__ import annotations

import copy
import hashlib
import os
import re
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from lightning_pipe.errors import ConfigError
from lightning_pipe.import_graph import PACKAGE, import_closure, package_data
from lightning_pipe.levels import level_tag

PACKAGE_ROOT = Path(__file__).resolve().parent
# Every command runs through the dispatcher (its argument parsing and error handling), so its
# own file is part of every version; its imports (all the stages' CLIs) are not followed.
DISPATCHER = "cli.py"


def _module(part: str) -> str:
    """``'policy'``, ``'schedules.py'``, ``'ingest/params.py'`` -> a ``lightning_pipe`` module name."""
    return ".".join([PACKAGE, *part.removesuffix(".py").replace("/", ".").split(".")])


def code_version(*stages: str) -> str:
    """sha256 (16 hex digits) of the files in the import closure of ``stages``.

    ``stages`` are names relative to the package: a stage (``'oracle'``: all of its
    modules) or a module (``'schedules'``). The closure follows every ``lightning_pipe``
    import transitively, in functions too; the data files beside its packages'
    ``__init__.py`` and the dispatcher's own file are added.
    """
    files = import_closure([_module(s) for s in stages], PACKAGE_ROOT)
    files += package_data(files)
    dispatcher = PACKAGE_ROOT / DISPATCHER
    if dispatcher.is_file() and dispatcher not in files:
        files.append(dispatcher)
    digest = hashlib.sha256()
    for f in sorted(files):
        digest.update(str(f.relative_to(PACKAGE_ROOT)).encode())
        digest.update(b"\0")
        digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


def _merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def sequence_settings(config: Mapping[str, Any], seq: str) -> dict[str, Any]:
    """A sequence's entry merged over ``config['recording']`` defaults."""
    if seq not in config["sequences"]:
        raise ConfigError(f"sequences.{seq}", "no such sequence")
    return _merge(config.get("recording", {}), config["sequences"][seq])


# The default configuration's name in Table I's comparison (so no variant may take it).
DEFAULT_MODEL = "default"
# The fine-tuning keys that choose Table I's held-out stills: every variant keeps the default's.
SPLIT_KEYS = ("heldout_fraction", "split_seed")


def clid_variant_settings(config: Mapping[str, Any], name: str) -> dict[str, Any]:
    """The clid block of the Table I comparison variant ``name``: ``clid_variants[name]``
    merged over ``clid`` and checked as a clid block, with the master seed (a ConfigError
    names the variant's own key, e.g. ``clid_variants.paper_literal.model.head``)."""
    from lightning_pipe.clid.config import PREFIX, parse_params

    key = f"clid_variants.{name}"
    if name not in config.get("clid_variants", {}):
        raise ConfigError(key, "no such variant")
    overrides = config["clid_variants"][name]
    _require(isinstance(overrides, Mapping), key, "must be a mapping of clid keys")
    _require("seed" not in overrides, f"{key}.seed",
             "is set by the workflow from the master seed; a variant may not change it")
    finetune = overrides.get("finetune", {})
    for split_key in SPLIT_KEYS:
        _require(not isinstance(finetune, Mapping) or split_key not in finetune,
                 f"{key}.finetune.{split_key}",
                 "a variant is scored on the default's held-out stills; it may not move them")
    merged = _merge(config["clid"], overrides)
    merged["seed"] = config["seed"]
    try:
        return parse_params(merged)
    except ConfigError as exc:
        raise ConfigError(key + exc.key.removeprefix(PREFIX), exc.problem) from exc


def _require(cond: bool, key: str, problem: str) -> None:
    if not cond:
        raise ConfigError(key, problem)


# Blocks whose ``seed`` the workflow sets from the master seed. SLAM's is the capture noise
# of relit frames, which must be the score caches' draw (one capture model: the image SLAM
# sees at level k is the one the oracle was scored on); CLID's feeds its training and the
# sequence check, which records relit frames with that same draw.
DERIVED_SEEDS = ("slam", "clid")


def _refuse_derived_seeds(config: Mapping[str, Any]) -> None:
    """A config that sets a seed the workflow derives from ``seed`` would be overridden
    silently; refuse it unless it equals the master seed."""
    from lightning_pipe.params import defaults

    master = config.get("seed", defaults("seed"))
    for block in DERIVED_SEEDS:
        section = config.get(block)
        if isinstance(section, Mapping) and "seed" in section:
            _require(section["seed"] == master, f"{block}.seed",
                     f"is set by the workflow from the master seed (seed: {master!r}); "
                     "set the top-level seed instead")


def _refuse_derived_interval(raw_policy: Any, config: Mapping[str, Any]) -> None:
    """``policy.decision_interval`` is set by the workflow from the online runs' frame rate
    and control rate; a config value that disagrees would be overridden silently."""
    if not isinstance(raw_policy, Mapping) or "decision_interval" not in raw_policy:
        return
    derived = decision_interval(config)
    _require(raw_policy["decision_interval"] == derived, "policy.decision_interval",
             "is set by the workflow from policy.online.frame_rate_hz / control_hz "
             f"(= {derived}); set control_hz instead")


def _require_whole_decision_interval(config: Mapping[str, Any]) -> None:
    """The policy decides every ``frame_rate_hz / control_hz`` frames: a whole number of at
    least one. Rounding another ratio would change the control rate silently (4 Hz at 10 Hz
    became 5 Hz) or give an interval of 0 (20 Hz)."""
    online = config["policy"]["online"]
    ratio = online["frame_rate_hz"] / online["control_hz"]
    _require(ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) < 1e-9, "policy.online.control_hz",
             f"must divide the frame rate {online['frame_rate_hz']:g} Hz into a whole number "
             f"of frames per decision, got {online['control_hz']:g} Hz ({ratio:g} frames)")


def _require_simulator_frame_rate(config: Mapping[str, Any]) -> None:
    """``policy.online.frame_rate_hz`` sets the decision interval only; the virtual robot
    records its online runs at its paths' own rate. Another value would give the policy
    another interval than the frames it sees, silently."""
    from lightning_pipe.sim.motion import FRAME_RATE_HZ as rate

    _require(config["policy"]["online"]["frame_rate_hz"] == rate, "policy.online.frame_rate_hz",
             f"must be the virtual robot's frame rate, {rate:g} Hz (its online runs record "
             "at that rate); set control_hz to change how often the policy decides")


def decision_interval(config: Mapping[str, Any]) -> int:
    """Frames per ILC decision: the online runs' frame rate over the light's control rate."""
    online = config["policy"]["online"]
    return int(round(online["frame_rate_hz"] / online["control_hz"]))


def check_config(config: dict[str, Any]) -> None:
    """Validate the config at load, fill every schema default in place, and check what the
    schema cannot express; each failure names the key.

    Runs when Snakemake parses the workflow, so ``snakemake -n`` refuses a typo, an unknown
    scenario or a name that would become a bad path before any job starts.
    """
    from lightning_pipe.params import validate_config
    from lightning_pipe.sim.scenarios import scenario_names

    _refuse_derived_seeds(config)
    raw_policy = copy.deepcopy(config.get("policy"))
    filled = validate_config(config)
    config.clear()
    config.update(filled)
    _require_whole_decision_interval(config)
    _refuse_derived_interval(raw_policy, config)
    _require_simulator_frame_rate(config)
    levels = [float(k) for k in config["levels"]]
    _require(levels == sorted(levels) and len(set(levels)) == len(levels), "levels",
             "must be strictly increasing")
    for k in levels:
        level_tag("k", k)
    sequences = config["sequences"]
    _require(len(sequences) > 0, "sequences", "needs at least one sequence")
    roles = {s: e["role"] for s, e in sequences.items()}
    _require("train" in roles.values(), "sequences",
             "needs at least one sequence with role: train (oracle tuning, policy training)")
    known = scenario_names()
    # The sensor blocks ingest reads: the schema's sensor also serves the simulator, whose
    # `cfa` ingest refuses (a recording's CFA comes from its data); refused here, at load.
    _check_ingest_sensor(config.get("recording", {}).get("sensor"), "recording.sensor")
    for seq, entry in sequences.items():
        check_name(seq, f"sequences.{seq}")
        _check_ingest_sensor(entry.get("sensor"), f"sequences.{seq}.sensor")
        _require(seq not in RESERVED_SEQUENCE_NAMES, f"sequences.{seq}",
                 "is a name the workflow gives its own files beside the sequences' "
                 "(e.g. logs/oracle/calibration.log); rename the sequence")
        settings = sequence_settings(config, seq)
        if entry["source"] == "sim":
            _require("scenario" in entry, f"sequences.{seq}.scenario",
                     "a simulated sequence needs a scenario name")
            _require(entry["scenario"] in known, f"sequences.{seq}.scenario",
                     f"unknown scenario {entry['scenario']!r} (known: {', '.join(known)})")
        else:
            _require("path" in entry, f"sequences.{seq}.path",
                     "a recorded sequence needs the path of its MCAP bag")
        for k in settings["references"]:
            level_tag("ref", k)
        _require(0.0 < settings["capture_level"] <= 1.0, f"sequences.{seq}.capture_level",
                 "the capture level must be in (0, 1]: CLID decomposes a lit frame")
    for name in config["clid_variants"]:
        check_name(name, f"clid_variants.{name}")
        _require(name != DEFAULT_MODEL, f"clid_variants.{name}",
                 "is the name of the default model's row in the comparison table")
        _require(name not in RESERVED_VARIANT_NAMES, f"clid_variants.{name}",
                 "is a name the workflow gives the variants' comparison files; rename it")
        clid_variant_settings(config, name)
    trained_on = {entry.get("scenario") for entry in config["sequences"].values()
                  if entry.get("role") == "train" and entry.get("source", "sim") == "sim"}
    for run, entry in config["policy"]["online"]["runs"].items():
        check_name(run, f"policy.online.runs.{run}")
        check_name(entry["scenario"], f"policy.online.runs.{run}.scenario")
        _require(entry["scenario"] in known, f"policy.online.runs.{run}.scenario",
                 f"unknown scenario {entry['scenario']!r} (known: {', '.join(known)})")
        # an online run tests the policy where it never trained: not a training building
        _require(entry["scenario"] not in trained_on, f"policy.online.runs.{run}.scenario",
                 f"{entry['scenario']!r} is a training sequence's building; an online run "
                 "must come from a building no training sequence does")


def _check_ingest_sensor(block: Any, key: str) -> None:
    from lightning_pipe.params import sensor_overrides

    if block is not None:
        sensor_overrides({key: block}, key)


# Names of the workflow's own files and folders that sit where a sequence's (or a CLID
# variant's) name does in a path: a sequence called ``calibration`` would share
# logs/oracle/calibration.log with the oracle's calibration, one called ``online``
# results/eval/online/ with the online runs. tests/test_config_checks.py derives these
# sets from the rule files' paths, so a new fixed path beside a wildcard fails there.
RESERVED_SEQUENCE_NAMES = frozenset({
    "calibration", "clid", "energy", "energy_terms", "eval", "mit.log", "mit.tsv", "online",
    "relighting", "relighting_variants", "static.log", "static.tsv", "tuning", "vocabulary",
    "vocabulary.log", "vocabulary.tsv"})
RESERVED_VARIANT_NAMES = frozenset({"relighting_models", "table.log", "table.tsv"})

# One pattern for every name that becomes a path component or a wildcard value (sequences,
# online runs, scenarios, reference tags): no separators, no shell characters, no '..'.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def check_name(name: Any, key: str) -> str:
    """``name`` if it is safe as a file name and a shell word; ConfigError naming ``key``."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or ".." in name \
            or len(name) > 64:
        raise ConfigError(key, f"bad name {name!r}: use letters, digits, '_', '.' and '-', "
                               "starting with a letter or digit, no '..'")
    return name


def sequences_with_role(config: Mapping[str, Any], role: str) -> list[str]:
    return [s for s, e in config["sequences"].items() if e["role"] == role]


def flatten(items: Iterable[Iterable[str]]) -> list[str]:
    return [x for group in items for x in group]


def use_interpreter_scripts() -> None:
    """Put the running interpreter's script directory first on PATH (idempotent)."""
    bindir = os.path.dirname(sys.executable)
    path = os.environ.get("PATH", "")
    if path.split(os.pathsep)[0] != bindir:
        os.environ["PATH"] = bindir + os.pathsep + path
