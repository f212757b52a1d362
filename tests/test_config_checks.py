# SPDX-License-Identifier: GPL-3.0-or-later
"""The config schema is the one source of defaults, and every bad config fails at load,
naming the key: at ``check_config`` and at ``snakemake -n`` (issue 13, "late config errors",
"shell injection", "path traversal"; issue 10, "the schema alone holds every default")."""

from __future__ import annotations

import copy
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import check_block, defaults, schema, validate_config
from lightning_pipe.workflow_support import check_config

ROOT = Path(__file__).resolve().parents[1]


def _config(name: str = "config.yaml") -> dict:
    return yaml.safe_load((ROOT / name).read_text())


def _walk_objects(node, path="$"):
    if isinstance(node, dict):
        if node.get("type") == "object" or "properties" in node:
            yield path, node
        for key, value in node.items():
            yield from _walk_objects(value, f"{path}.{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _walk_objects(value, f"{path}[{i}]")


def test_every_schema_block_is_closed():
    """additionalProperties: false (or a schema for named entries) on every object."""
    for path, node in _walk_objects(schema()):
        if path.endswith(".options") or path.endswith(".env"):
            continue  # free-form by design: passed on as is
        if path.endswith(".clid_variants.additionalProperties"):
            continue  # partial clid blocks, checked key by key as clid blocks (check_config)
        assert "additionalProperties" in node, f"{path} is open"


def test_every_leaf_has_a_default_unless_required_or_per_entry():
    """Block properties carry a default (keys of named entries and optional overrides excepted)."""
    exempt = ("sequences", "$defs.sensor", "$defs.intrinsics", "runs", "weights.oneOf",
              "vocabulary_path", "max_matches")
    for path, node in _walk_objects(schema()):
        for key, prop in node.get("properties", {}).items():
            if any(e in f"{path}.{key}" for e in exempt):
                continue
            if key in node.get("required", []) or key == "name":
                continue
            assert "default" in prop or "$ref" in prop, f"{path}.{key} has no default"


@pytest.mark.parametrize("name", ["config.yaml", "config/test.yaml"])
def test_shipped_configs_pass(name):
    config = _config(name)
    check_config(config)
    assert config["slam"]["orb"]["n_features"] > 0  # filled from the schema


def test_code_takes_its_defaults_from_the_schema():
    from lightning_pipe.clid.config import DEFAULTS as CLID
    from lightning_pipe.evaluation.aggregate import EVAL_DEFAULTS
    from lightning_pipe.policy.params import PolicyParams
    from lightning_pipe.slam.settings import DEFAULTS as SLAM
    from lightning_pipe.tuning.study import DEFAULTS as TUNING

    assert defaults("clid") == CLID
    assert defaults("tuning") == TUNING
    assert EVAL_DEFAULTS["power"] == defaults("power")
    assert SLAM["orb"] == defaults("slam")["orb"]
    assert PolicyParams().epochs == defaults("policy")["epochs"]
    cfg = _config()
    # config.yaml and the schema agree on the static scene count (was 48 / 200 / 160)
    assert cfg["static"]["scenes"] == defaults("static")["scenes"]


BAD = [
    # (mutation, key named in the error)
    (lambda c: c["sequences"]["darklab"].update(scenario="$(touch /tmp/x)office_loop"),
     "sequences.darklab.scenario"),
    (lambda c: c["sequences"]["darklab"].update(scenario="nowhere"), "sequences.darklab.scenario"),
    (lambda c: c["policy"]["online"]["runs"].update({"../../evil": {"scenario": "darklab"}}),
     "policy.online.runs.../../evil"),
    (lambda c: c["policy"]["online"]["runs"]["dark_hall"].update(scenario="../x"),
     "policy.online.runs.dark_hall.scenario"),
    (lambda c: c["sequences"].update({"a b": {"source": "sim", "role": "train",
                                              "scenario": "darklab"}}), "sequences.a b"),
    (lambda c: c["sequences"]["darklab"].update(reference_paths={"../r": "x.mcap"}),
     "sequences.darklab.reference_paths.../r"),
    (lambda c: c["clid"]["pretrain"].update(stpes=3), "clid.pretrain.stpes"),
    (lambda c: c["clid"]["model"].update(deph=3), "clid.model.deph"),
    (lambda c: c["slam"].update(repeat=3), "slam.repeat"),
    (lambda c: c["slam"]["vocabulary"].update(brancing=3), "slam.vocabulary.brancing"),
    (lambda c: c["tuning"].update(trails=3), "tuning.trails"),
    (lambda c: c["policy"].update(epoch=3), "policy.epoch"),
    (lambda c: c["policy"]["online"].update(control=3), "policy.online.control"),
    (lambda c: c["scores"]["matcher"].update(nfeaturs=3), "scores.matcher.nfeaturs"),
    (lambda c: c["scores"]["matcher"].update(name="sift"), "scores.matcher.name"),
    (lambda c: c["scores"]["scorer"].update(cel=3), "scores.scorer.cel"),
    (lambda c: c["oracle"]["feedback"].update(kpp=3), "oracle.feedback.kpp"),
    (lambda c: c.update(sequences={}), "sequences"),
    (lambda c: [e.update(role="eval") for e in c["sequences"].values()], "sequences"),
    (lambda c: c["sequences"]["darklab"].update(intrinsics={"fx": 1, "fy": 1, "cx": 1}),
     "sequences.darklab.intrinsics"),
    # seeds the workflow derives from the master seed: overriding them would be silent
    (lambda c: c["slam"].update(seed=3), "slam.seed"),
    (lambda c: c["clid"].update(seed=1), "clid.seed"),
    # Table I's CLID variants: checked as clid blocks, named by their own keys
    (lambda c: c["clid_variants"].update(x={"model": {"haed": "direct"}}),
     "clid_variants.x.model.haed"),
    (lambda c: c["clid_variants"].update(x={"model": {"head": "softplus"}}),
     "clid_variants.x.model.head"),
    (lambda c: c["clid_variants"].update({"../x": {}}), "clid_variants.../x"),
    (lambda c: c["clid_variants"].update(default={}), "clid_variants.default"),
    (lambda c: c["clid_variants"].update(x={"seed": 3}), "clid_variants.x.seed"),
    (lambda c: c["clid_variants"].update(x={"finetune": {"split_seed": 3}}),
     "clid_variants.x.finetune.split_seed"),
    # the simulator's sensor field that ingest refuses: at load, not at the ingest job
    (lambda c: c["recording"].setdefault("sensor", {}).update(cfa="RGGB"), "recording.sensor.cfa"),
    (lambda c: c["sequences"]["darklab"].update(sensor={"cfa": "BGGR"}),
     "sequences.darklab.sensor.cfa"),
    # names the workflow gives its own files beside the sequences' (or variants')
    (lambda c: c["sequences"].update(calibration=c["sequences"].pop("darklab")),
     "sequences.calibration"),
    (lambda c: c["sequences"].update(online=c["sequences"].pop("darklab")), "sequences.online"),
    (lambda c: c["clid_variants"].update(relighting_models={}), "clid_variants.relighting_models"),
    # derived from policy.online.frame_rate_hz / control_hz (10 / 1): overridden otherwise
    (lambda c: c["policy"].update(decision_interval=7), "policy.decision_interval"),
    # the virtual robot records at 10 Hz: another frame rate would only change the interval
    (lambda c: c["policy"]["online"].update(frame_rate_hz=20), "policy.online.frame_rate_hz"),
    # a control rate that is no whole fraction of the frame rate (20 Hz: 0 frames; 4 Hz: 2.5)
    (lambda c: c["policy"]["online"].update(control_hz=20), "policy.online.control_hz"),
    (lambda c: c["policy"]["online"].update(control_hz=4), "policy.online.control_hz"),
    # an online run in a training sequence's building would test ILC where it trained
    (lambda c: c["policy"]["online"]["runs"].update(leak={"scenario": "darklab", "seed": 11}),
     "policy.online.runs.leak.scenario"),
]


@pytest.mark.parametrize("mutate,key", BAD)
def test_bad_configs_fail_at_load_naming_the_key(mutate, key):
    config = copy.deepcopy(_config())
    mutate(config)
    with pytest.raises(ConfigError) as info:
        check_config(config)
    assert info.value.key == key, str(info.value)


def _names_beside(wildcard: str) -> set[str]:
    """Every fixed path component that sits where ``{wildcard}`` does in some path of the
    rule files (a file or folder a value of the wildcard would share or clash with)."""
    import re

    text = "".join(f.read_text() for f in sorted((ROOT / "workflow" / "rules").glob("*.smk")))
    paths = set(re.findall(r'"((?:results|logs|benchmarks|data)/[^"\s]*)"', text))
    names = set()
    for path in paths:
        at = path.find("{" + wildcard)
        if at < 0:
            continue
        prefix = path[:at]
        suffix = path[at:].split("}", 1)[1].split("/", 1)[0]  # after the wildcard, same part
        for other in paths - {path}:
            if not other.startswith(prefix):
                continue
            part = other[len(prefix):].split("/", 1)[0]
            if part.startswith("{") or not part.endswith(suffix):
                continue
            name = part[:len(part) - len(suffix)] if suffix else part
            if name and "{" not in name:
                names.add(name)
    return names


def test_reserved_names_cover_every_fixed_path_beside_a_name_wildcard():
    from lightning_pipe.workflow_support import RESERVED_SEQUENCE_NAMES, RESERVED_VARIANT_NAMES

    assert {"calibration", "energy_terms", "online"} <= _names_beside("seq")
    assert _names_beside("seq") <= RESERVED_SEQUENCE_NAMES
    assert _names_beside("variant") <= RESERVED_VARIANT_NAMES
    assert _names_beside("run") == set()  # online runs live in folders of their own


def test_recorded_sequence_with_intrinsics_passes():
    """The example of the README section "Bring your own recording"."""
    config = _config()
    config["sequences"]["euroc_mh01"] = {
        "source": "recorded", "path": "data/sequences/euroc_mh01.mcap", "role": "eval",
        "capture_level": 0.5, "references": [],
        "topics": {"image": "/cam0/image_raw", "pose": "/leica/pose"},
        "sensor": {"black_level": 16, "white_level": 255},
        "intrinsics": {"fx": 458.654, "fy": 457.296, "cx": 367.215, "cy": 248.375,
                       "distortion_model": "plumb_bob", "distortion": [-0.28, 0.07, 0.0, 0.0]}}
    check_config(config)
    config["sequences"]["euroc_mh01"]["intrinsic"] = {}
    with pytest.raises(ConfigError, match="'sequences.euroc_mh01.intrinsic': unknown key"):
        check_config(config)


def test_check_block_fills_and_refuses():
    assert check_block("slam.orb", {"n_levels": 4})["n_features"] == defaults("slam")["orb"][
        "n_features"]
    with pytest.raises(ConfigError, match="slam.orb.nlevels"):
        check_block("slam.orb", {"nlevels": 4})
    with pytest.raises(ConfigError, match="'evaluation.levels"):
        check_block("evaluation", {"levels": [0.5]}, extra={"levels": "levels"})


def test_validate_config_does_not_touch_its_input():
    config = _config("config/test.yaml")
    before = copy.deepcopy(config)
    validate_config(config)
    assert config == before


def _snakemake(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    exe = shutil.which("snakemake", path=os.path.dirname(sys.executable)) or "snakemake"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run([exe, "-n", "--snakefile", str(ROOT / "Snakefile"), *args], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=120)


def _jobs(out: str) -> int:
    for line in out.splitlines():
        if line.startswith("total"):
            return int(line.split()[1])
    raise AssertionError(out[-2000:])


def test_configfile_stands_on_its_own(tmp_path):
    """--configfile X gives the DAG of X alone, whatever config.yaml holds. Every count is of
    the whole DAG (-F), so a checkout that already holds a finished run compares the same."""
    alone = _snakemake("-F", "--configfile", "config/test.yaml")
    assert alone.returncode == 0, alone.stderr[-2000:]
    # the same config with no config.yaml beside it: the same DAG
    work = tmp_path / "w"
    (work / "config").mkdir(parents=True)
    shutil.copy(ROOT / "config/test.yaml", work / "config/test.yaml")
    shutil.copytree(ROOT / "workflow", work / "workflow")
    shutil.copy(ROOT / "Snakefile", work / "Snakefile")
    apart = subprocess.run(
        [shutil.which("snakemake", path=os.path.dirname(sys.executable)) or "snakemake", "-n",
         "-F", "--configfile", "config/test.yaml"], cwd=work, capture_output=True, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")}, timeout=120)
    assert apart.returncode == 0, apart.stderr[-2000:]
    assert _jobs(alone.stdout) == _jobs(apart.stdout)
    assert _jobs(alone.stdout) < _jobs(_snakemake("-F").stdout)


@pytest.mark.parametrize("mutate,key", [BAD[0], BAD[2], BAD[6], BAD[13], BAD[17]])
def test_snakemake_dry_run_refuses_bad_configs(tmp_path, mutate, key):
    config = _config("config/test.yaml")
    # the test config's names, for the mutations written against config.yaml
    config["sequences"]["darklab"] = config["sequences"].pop("tiny_train")
    config["scores"].setdefault("scorer", {"name": "stability"})
    config["policy"]["online"]["runs"]["dark_hall"] = {"scenario": "dark_hall"}
    mutate(config)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(config))
    result = _snakemake("--configfile", str(path))
    assert result.returncode != 0
    assert f"config key '{key}'" in result.stdout + result.stderr


def test_repeated_real_capture_runs_decode_their_frames_once(tmp_path):
    """Every repeat of a real-capture condition (reference, own recording, replay, online)
    reads one decoding of its frames (``slam-render --frames``) instead of decoding them
    itself; a one-run condition decodes inside its run."""
    targets = ["results/slam/darklab/real100/run1", "results/slam/darklab/recording/run2",
               "results/slam/darklab/captured_oracle/run0",
               "results/slam/online/dark_hall/ilc/run1"]
    # -F: plan every job of the targets, whatever the working tree already holds
    dry = _snakemake("-p", "-F", "--", *targets)
    assert dry.returncode == 0, dry.stderr[-2000:]
    # (the replay's oracle needs the tracking risk's training sweep runs: relit, not these)
    runs = [line for line in dry.stdout.splitlines() if "lightning-pipe slam-run" in line
            and any(f"--out {t} " in line for t in targets)]
    assert len(runs) == len(targets)
    assert all("--rendered results/slam/" in line for line in runs), runs
    # (the oracle's calibration also plans the training sequences' reference runs: not these)
    renders = [line for line in dry.stdout.splitlines()
               if "lightning-pipe slam-render --frames" in line
               and any(f"--out {t.rsplit('/', 1)[0]}/rendered " in line for t in targets)]
    assert len(renders) == len(targets)
    single = _config("config.yaml")
    single["slam"]["repeats"] = 1
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(single))
    dry = _snakemake("-p", "-F", "--configfile", str(path), "--", targets[0])
    assert dry.returncode == 0, dry.stderr[-2000:]
    assert "--rendered" not in dry.stdout and "slam-render" not in dry.stdout


def test_a_recorded_bag_at_the_simulators_paths_is_an_input(tmp_path):
    """The README's walk-through puts the bag at data/sequences/<seq>.mcap, and references at
    data/references/<seq>/refNNN.mcap: the simulator's own output paths. The simulator rules
    match only simulated sequences, so the dry run reads the user's files (found by a review:
    before, Snakemake chose simulate_sequence for them and failed on a missing 'scenario')."""
    config = _config("config/test.yaml")
    config["sequences"]["euroc_mh01"] = {
        "source": "recorded", "path": "data/sequences/euroc_mh01.mcap", "role": "eval",
        "capture_level": 0.5, "references": [0.0, 1.0],
        "topics": {"image": "/cam0/image_raw", "pose": "/leica/pose"},
        "sensor": {"black_level": 16, "white_level": 255},
        "intrinsics": {"fx": 458.654, "fy": 457.296, "cx": 367.215, "cy": 248.375}}
    path = tmp_path / "byo.yaml"
    path.write_text(yaml.safe_dump(config))
    for bag in ("data/sequences/euroc_mh01.mcap", "data/references/euroc_mh01/ref000.mcap",
                "data/references/euroc_mh01/ref100.mcap"):
        (tmp_path / bag).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / bag).write_bytes(b"")   # the dry run plans; it does not read the bags
    dry = _snakemake("-p", "-d", str(tmp_path), "--configfile", str(path), "--",
                     "results/frames/euroc_mh01/capture.parquet",
                     "results/frames/euroc_mh01/ref100.parquet", cwd=tmp_path)
    assert dry.returncode == 0, (dry.stdout + dry.stderr)[-2000:]
    assert "rule simulate_" not in dry.stdout
    assert dry.stdout.count("rule ingest_sequence") == 2


def test_the_recording_sensor_reaches_the_online_runs(tmp_path):
    """recording.sensor is the virtual robot's sensor offline and online alike: the policy is
    judged on the sensor it was trained on, and changing the key reruns the online runs. The
    static stills CLID fine-tunes on as its own captures carry it too."""
    config = _config("config/test.yaml")
    config.setdefault("recording", {})["sensor"] = {"read_noise_e": 9.0}
    path = tmp_path / "sensor.yaml"
    path.write_text(yaml.safe_dump(config))
    dry = _snakemake("-p", "-F", "-d", str(tmp_path), "--configfile", str(path), "--",
                     "results/tables", cwd=tmp_path)
    assert dry.returncode == 0, dry.stderr[-2000:]
    lines = dry.stdout.splitlines()
    online = [line for line in lines if "lightning-pipe rollout-online" in line]
    offline = [line for line in lines if "lightning-pipe simulate-sequence" in line]
    stills = [line for line in lines if "lightning-pipe simulate-static" in line]
    assert online and offline and stills
    assert all("read_noise_e" in line for line in online + offline + stills)


def test_derived_seeds_equal_to_the_master_seed_pass():
    config = copy.deepcopy(_config())
    config["seed"] = 4
    config["slam"]["seed"] = 4
    config["clid"]["seed"] = 4
    check_config(config)
    assert config["slam"]["seed"] == 4


def test_a_decision_interval_equal_to_the_derived_one_passes():
    config = copy.deepcopy(_config())
    online = config["policy"]["online"]
    config["policy"]["decision_interval"] = round(online["frame_rate_hz"] / online["control_hz"])
    check_config(config)


def test_slam_records_relit_frames_with_the_score_caches_seed(tmp_path):
    """One capture model: every SLAM job (a condition's render and runs, tuning's runs) and
    the score caches get the master seed, so a relit run records the very frame the oracle
    was scored on (slam.seed is the workflow's, not a knob of its own)."""
    import json
    import shlex

    config = _config("config.yaml")
    config["seed"] = 7
    path = tmp_path / "seed7.yaml"
    path.write_text(yaml.safe_dump(config))
    targets = ["results/slam/office_loop/const020/run0",
               "results/scores/office_loop/chunk0.npz", "results/tuning/seed0/worker0.json"]
    dry = _snakemake("-p", "-F", "--configfile", str(path), "--", *targets)
    assert dry.returncode == 0, dry.stderr[-2000:]
    seeds = {}
    for line in dry.stdout.splitlines():
        at = line.find("lightning-pipe ")
        words = shlex.split(line[at:]) if at >= 0 else []
        if words[1:2] in (["slam-run"], ["slam-render"], ["scores"]):
            seeds[words[1]] = json.loads(words[words.index("--params") + 1])["seed"]
        elif words[1:2] == ["tune-worker"]:
            seeds["tune-worker"] = json.loads(words[words.index("--slam-params") + 1])["seed"]
    assert seeds == {"slam-run": 7, "slam-render": 7, "scores": 7, "tune-worker": 7}, seeds


def test_changing_the_oracle_reruns_none_of_the_baseline_schedules(tmp_path):
    """The constant and feedback schedules get only the keys they read (and a code version
    without the solver): recalibrating or reweighting the oracle changes the oracle's job and
    leaves the baselines', and so their SLAM runs, as they were."""
    import shlex

    from lightning_pipe.import_graph import import_closure
    from lightning_pipe.workflow_support import PACKAGE_ROOT, _module

    closure = {p.relative_to(PACKAGE_ROOT).as_posix()
               for p in import_closure([_module("oracle/baselines_cli.py")], PACKAGE_ROOT)}
    assert "oracle/baselines.py" in closure
    assert not closure & {"oracle/cli.py", "oracle/solve.py", "oracle/risk.py",
                          "oracle/trust.py", "oracle/dp.py", "oracle/energy.py"}, closure

    config = _config("config.yaml")
    config["oracle"]["weights"] = {"lambda_D": 1.0, "lambda_P": 0.5, "lambda_M": 1.0,
                                   "lambda_S": 0.2}
    config["oracle"]["calibration"] = {"tracking_risk": {"weight": 0.0},
                                       "relit_trust": {"enabled": False}}
    changed = tmp_path / "changed.yaml"
    changed.write_text(yaml.safe_dump(config))
    targets = [f"results/schedules/office_loop/{s}.parquet"
               for s in ("const020", "feedback", "oracle")]

    def commands(*args: str) -> dict[str, list[str]]:
        """The planned command that writes each target, by kind. ``-F`` also plans the
        calibration's sweep schedules of the training sequences (with the tracking risk on),
        in an order a dry run does not fix, so a command is picked by the file it writes."""
        dry = _snakemake("-p", "-F", *args, "--", *targets)
        assert dry.returncode == 0, dry.stderr[-2000:]
        out = {}
        for line in dry.stdout.splitlines():
            at = line.find("lightning-pipe ")
            words = shlex.split(line[at:]) if at >= 0 else []
            if (words[1:2] in (["schedule-constant"], ["schedule-feedback"], ["oracle"])
                    and set(words) & set(targets)):
                assert words[1] not in out, (out[words[1]], words)
                out[words[1]] = words
        return out

    before, after = commands(), commands("--configfile", str(changed))
    assert set(before) == {"schedule-constant", "schedule-feedback", "oracle"}, before
    assert before["schedule-constant"] == after["schedule-constant"]
    assert before["schedule-feedback"] == after["schedule-feedback"]
    assert before["oracle"] != after["oracle"]


def test_adding_a_stability_seed_reruns_none_of_the_primary_study(tmp_path):
    """A stability seed is a study of its own: adding one to a finished run must leave the
    primary study's jobs (and so its oracle schedules and their SLAM runs) as they were, and
    only the report must see the new seed."""
    import shlex

    config = _config("config.yaml")
    assert config["tuning"].get("stability_seeds", []) == []
    config["tuning"]["stability_seeds"] = [1]
    changed = tmp_path / "seed1.yaml"
    changed.write_text(yaml.safe_dump(config, sort_keys=False))  # the sequences' order is theirs
    study_kinds = ("tune-init", "tune-worker", "tune-best")

    def commands(*args: str) -> dict[str, set[tuple[str, ...]]]:
        dry = _snakemake("-p", "-F", *args, "--", "results/eval/tuning/tuning_seeds.csv")
        assert dry.returncode == 0, dry.stderr[-2000:]
        out: dict[str, set[tuple[str, ...]]] = {}
        for line in dry.stdout.splitlines():
            at = line.find("lightning-pipe ")
            words = shlex.split(line[at:]) if at >= 0 else []
            if words[1:2] in ([k] for k in (*study_kinds, "tune-report")):
                out.setdefault(words[1], set()).add(tuple(words))
        return out

    before, after = commands(), commands("--configfile", str(changed))
    for kind in study_kinds:
        assert before[kind], kind
        seed0 = {c for c in after[kind] if any("seed0" in w for w in c)}
        assert seed0 == before[kind], kind
        assert any("seed1" in w for c in after[kind] - seed0 for w in c), kind
    assert before["tune-report"] != after["tune-report"]


def test_the_calibration_compares_each_training_reference_with_its_relit_runs():
    """The relit-trust check gets, for every training sequence and reference level other
    than the capture's, the relit constant runs and the recorded runs of that level; no eval
    sequence's run (the check is training data only)."""
    import shlex

    dry = _snakemake("-p", "-F", "--", "results/oracle/calibration.json")
    assert dry.returncode == 0, dry.stderr[-2000:]
    line = next(x for x in dry.stdout.splitlines() if "lightning-pipe oracle-calibrate" in x)
    words = shlex.split(line.split("Shell command:", 1)[-1])
    runs = [tuple(words[i + 1:i + 5]) for i, w in enumerate(words) if w == "--trust-run"]
    config = _config("config.yaml")
    train = [s for s, e in config["sequences"].items() if e.get("role") == "train"]
    repeats = config["slam"]["repeats"]
    expected = {(s, f"{k}", source, f"results/slam/{s}/{cond}{round(k * 100):03d}/run{r}")
                for s in train for k in (0.0, 1.0)
                for source, cond in (("relit", "const"), ("recorded", "real"))
                for r in range(repeats)}
    assert set(runs) == expected and len(runs) == len(expected)
    assert "--capture-level 0.5" in line


def test_a_training_sequence_captured_at_another_level_is_refused_naming_its_key(tmp_path):
    """The relit-trust check compares every training sequence against one capture level."""
    config = _config("config.yaml")
    config["sequences"]["darklab"]["capture_level"] = 0.4
    path = tmp_path / "mixed.yaml"
    path.write_text(yaml.safe_dump(config))
    result = _snakemake("--configfile", str(path))
    assert result.returncode != 0
    assert "config key 'sequences.darklab.capture_level'" in result.stdout + result.stderr
    config["oracle"]["calibration"] = {"relit_trust": {"enabled": False}}
    path.write_text(yaml.safe_dump(config))
    assert _snakemake("--configfile", str(path)).returncode == 0


def test_changing_fine_tuning_leaves_the_pretraining_command_as_it_was(tmp_path):
    """Pre-training gets only the keys it reads, so a longer fine-tuning (or another relight
    or evaluation setting) retrains the fine-tuning alone; a pre-training key changes both."""
    import shlex

    def commands(config: dict, name: str) -> dict[str, list[str]]:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(config))
        dry = _snakemake("-p", "-F", "--configfile", str(path), "--", "results/clid/model.pt")
        assert dry.returncode == 0, dry.stderr[-2000:]
        out = {}
        for line in dry.stdout.splitlines():
            at = line.find("lightning-pipe clid-train ")
            if at >= 0:
                words = shlex.split(line[at:])
                out["finetune" if "--static" in words else "pretrain"] = words
        assert set(out) == {"pretrain", "finetune"}, dry.stdout[-2000:]
        return out

    config = _config("config.yaml")
    before = commands(config, "default.yaml")
    longer = copy.deepcopy(config)
    longer["clid"]["finetune"]["steps"] = 2 * config["clid"]["finetune"]["steps"]
    longer["clid"]["denoise"]["window"] = 3
    after = commands(longer, "longer.yaml")
    assert after["pretrain"] == before["pretrain"]
    assert after["finetune"] != before["finetune"]
    lr = copy.deepcopy(config)
    lr["clid"]["pretrain"]["lr"] = config["clid"]["pretrain"]["lr"] / 2
    assert commands(lr, "lr.yaml")["pretrain"] != before["pretrain"]


def test_a_clid_variant_is_trained_and_scored_beside_the_default(tmp_path):
    """`snakemake clid_variants` trains each variant on the default's stills; one that changes
    nothing pre-training reads fine-tunes from the default's pre-trained checkpoint."""
    config = _config("config/test.yaml")
    config["clid_variants"] = {"literal": {"model": {"head": "direct", "light_channels": 1}},
                               "longer": {"finetune": {"steps": 7}}}
    path = tmp_path / "variants.yaml"
    path.write_text(yaml.safe_dump(config))
    dry = _snakemake("-p", "-F", "--configfile", str(path), "--", "clid_variants")
    assert dry.returncode == 0, dry.stderr[-2000:]
    shell = [line for line in dry.stdout.splitlines() if "lightning-pipe" in line]
    pretrains = [line for line in shell if "clid-train --mit" in line]
    assert len(pretrains) == 2  # the default's and the literal model's: not "longer"'s
    assert any('"head": "direct"' in line for line in pretrains)
    longer = [line for line in shell if "--out results/clid/variants/longer/model.pt" in line]
    assert len(longer) == 1 and "--init results/clid/pretrained.pt" in longer[0]
    assert '"steps": 7' in longer[0]
    table = [line for line in shell if "lightning-pipe relighting-models" in line]
    assert len(table) == 1
    assert "default=results/eval/relighting/relighting.csv literal=" in table[0]



# (config change, target, commands it must leave as they were, commands it must change): a
# key that only a later command reads reaches that command alone, so changing a figure's or a
# recheck's setting retrains, relights, recalibrates or retunes nothing.
LATER_KEYS = [
    (lambda c: c["clid"].setdefault("eval", {}).update(figure_steps=5),
     ("results/eval/relighting/relighting.csv", "results/relit/office_loop.parquet"),
     {"clid-train", "relight"}, {"relight-eval"}),
    (lambda c: c["clid"]["denoise"].update(window=3),
     ("results/eval/relighting/relighting.csv", "results/relit/office_loop.parquet"),
     {"clid-train"}, {"relight", "relight-eval"}),
    (lambda c: c["oracle"].update(figure={"insets": 3}),
     ("results/figures/oracle_office_loop.png",),
     {"oracle-calibrate", "oracle"}, {"schedule-figure"}),
    (lambda c: c["tuning"].update(recheck={"trials": 2, "repeats": 2}),
     ("results/tuning/seed0/weights.yaml",),
     {"tune-init", "tune-worker"}, {"tune-best"}),
]


@pytest.mark.parametrize("mutate,targets,kept,changed", LATER_KEYS)
def test_a_key_only_a_later_command_reads_reruns_only_that_command(tmp_path, mutate, targets,
                                                                   kept, changed):
    import shlex

    def commands(config: dict, name: str) -> dict[str, set[tuple[str, ...]]]:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(config, sort_keys=False))
        dry = _snakemake("-p", "-F", "--configfile", str(path), "--", *targets)
        assert dry.returncode == 0, dry.stderr[-2000:]
        out: dict[str, set[tuple[str, ...]]] = {}
        for line in dry.stdout.splitlines():
            at = line.find("lightning-pipe ")
            words = shlex.split(line[at:]) if at >= 0 else []
            if words[1:2] and words[1] in kept | changed:
                out.setdefault(words[1], set()).add(tuple(words))
        assert set(out) == kept | changed, sorted(out)
        return out

    config = _config("config.yaml")
    before = commands(config, "default.yaml")
    edited = copy.deepcopy(config)
    mutate(edited)
    after = commands(edited, "edited.yaml")
    for kind in kept:
        assert after[kind] == before[kind], kind
    for kind in changed:
        assert after[kind] != before[kind], kind


def test_a_scorers_weights_file_is_an_input_of_the_score_jobs(tmp_path):
    """A checkpoint replaced at the same path must rerun the scores, so the file the scorer
    loads (R2D2's ``weights``) is an input of every score job, not only a path in params."""
    config = _config("config/test.yaml")
    config["scores"]["scorer"] = {"name": "r2d2", "weights": "data/weights/r2d2.pt"}
    path = tmp_path / "r2d2.yaml"
    path.write_text(yaml.safe_dump(config))
    target = ["--", "results/scores/tiny_train.npz"]
    missing = _snakemake("-F", "-d", str(tmp_path), "--configfile", str(path), *target,
                         cwd=tmp_path)
    assert missing.returncode != 0 and "data/weights/r2d2.pt" in missing.stdout + missing.stderr
    (tmp_path / "data/weights").mkdir(parents=True)
    (tmp_path / "data/weights/r2d2.pt").write_bytes(b"")
    dry = _snakemake("-F", "-d", str(tmp_path), "--configfile", str(path), *target, cwd=tmp_path)
    assert dry.returncode == 0, dry.stderr[-2000:]
