"""Config checks beyond the schema, recording names and stage code versions."""

import copy

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from lightning_pipe.errors import ConfigError
from lightning_pipe.levels import level_tag
from lightning_pipe.workflow_support import (
    check_config,
    clid_variant_settings,
    code_version,
    sequence_settings,
)

BASE = {
    "levels": [0.0, 0.5, 1.0],
    "recording": {"capture_level": 0.5, "references": [0.0, 1.0], "topics": {"image": "/a"}},
    "sequences": {
        "a": {"source": "sim", "scenario": "darklab", "role": "train"},
        "b": {"source": "recorded", "path": "data/sequences/b.mcap", "role": "eval",
              "topics": {"image": "/b"}},
    },
}


def test_valid_config_passes():
    check_config(BASE)


@given(st.integers(min_value=0, max_value=100))
def test_level_tag_round_trips_whole_percents(percent):
    tag = level_tag("ref", percent / 100)
    assert tag == f"ref{percent:03d}" and int(tag[3:]) == percent


def test_level_tag_refuses_fractional_percent():
    with pytest.raises(ConfigError, match="whole percent"):
        level_tag("ref", 0.125)


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda c: c.update(levels=[0.0, 1.0, 0.5]), "levels"),
        (lambda c: c["sequences"]["a"].update(role="eval"), "sequences"),
        (lambda c: c["sequences"]["a"].pop("scenario"), "sequences.a.scenario"),
        (lambda c: c["sequences"]["b"].pop("path"), "sequences.b.path"),
        (lambda c: c["sequences"]["b"].update(capture_level=0.0), "sequences.b.capture_level"),
        (lambda c: c["sequences"].update({"bad name": {"source": "sim", "scenario": "x",
                                                       "role": "train"}}), "sequences.bad name"),
    ],
)
def test_bad_config_names_the_key(mutate, key):
    config = copy.deepcopy(BASE)
    mutate(config)
    with pytest.raises(ConfigError) as err:
        check_config(config)
    assert err.value.key == key


def test_sequence_settings_merge_defaults_and_overrides():
    s = sequence_settings(BASE, "b")
    assert s["topics"]["image"] == "/b" and s["capture_level"] == 0.5
    assert BASE["recording"]["topics"]["image"] == "/a"  # defaults not mutated


STAGES = ("clid", "evaluation", "ingest", "oracle", "policy", "report", "scores", "sim", "slam",
          "tuning")


def _package(tmp_path, files):
    root = tmp_path / "lightning_pipe"
    for rel, text in {"__init__.py": "", "cli.py": "", **files}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def test_code_version_follows_the_imports_not_the_folders(tmp_path, monkeypatch):
    import lightning_pipe.workflow_support as ws

    root = _package(tmp_path, {
        "ground.py": "x = 1\n",
        "other.py": "y = 1\n",
        "a/__init__.py": "",
        "a/x.py": "def f():\n    from lightning_pipe.ground import x\n    return x\n",
        "b/__init__.py": "from . import y\n",
        "b/y.py": "from lightning_pipe import other\n",
    })
    monkeypatch.setattr(ws, "PACKAGE_ROOT", root)
    before = {s: code_version(s) for s in ("a", "b")}
    assert code_version("a") == before["a"]
    (root / "ground.py").write_text("x = 2\n")  # imported inside a function of a only
    assert code_version("a") != before["a"] and code_version("b") == before["b"]
    before = {s: code_version(s) for s in ("a", "b")}
    (root / "other.py").write_text("y = 2\n")  # reached by b through a relative import
    assert code_version("a") == before["a"] and code_version("b") != before["b"]
    before = {s: code_version(s) for s in ("a", "b")}
    (root / "b" / "table.yaml").write_text("k: 1\n")  # package data of b
    assert code_version("a") == before["a"] and code_version("b") != before["b"]
    before = {s: code_version(s) for s in ("a", "b")}
    (root / "b" / "schemas").mkdir()  # a data folder of b that is no package (config schema)
    (root / "b" / "schemas" / "config.schema.yaml").write_text("k: 1\n")
    assert code_version("a") == before["a"] and code_version("b") != before["b"]
    before = {s: code_version(s) for s in ("a", "b")}
    (root / "cli.py").write_text("# the dispatcher runs every command\n")
    assert all(code_version(s) != before[s] for s in ("a", "b"))
    with pytest.raises(FileNotFoundError):
        code_version("nope")


@pytest.mark.parametrize("module", ["params.py", "scores/cache.py", "slam/runner.py",
                                    "evaluation/aggregate.py", "clid/model.py", "power.py"])
def test_touching_a_module_reruns_exactly_the_stages_that_import_it(tmp_path, monkeypatch, module):
    """On a copy of the real package: the stages whose version changes are the stages whose
    import closure holds the module, and the closure is what the source says."""
    import shutil

    import lightning_pipe.workflow_support as ws
    from lightning_pipe.import_graph import import_closure

    root = tmp_path / "lightning_pipe"
    shutil.copytree(ws.PACKAGE_ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(ws, "PACKAGE_ROOT", root)
    users = {s for s in STAGES
             if root / module in import_closure([f"lightning_pipe.{s}"], root)}
    before = {s: code_version(s) for s in STAGES}
    with open(root / module, "a") as fh:
        fh.write("# touched\n")
    changed = {s for s in STAGES if code_version(s) != before[s]}
    assert changed == users
    stage = module.split("/")[0]
    if stage in STAGES:
        assert stage in changed


def test_the_oracle_version_covers_the_checker_of_its_parameters():
    """The drift that motivated closures: the oracle's parameters are checked in params.py."""
    import lightning_pipe.workflow_support as ws
    from lightning_pipe.import_graph import import_closure

    closure = import_closure(["lightning_pipe.oracle"], ws.PACKAGE_ROOT)
    assert ws.PACKAGE_ROOT / "params.py" in closure
    assert ws.PACKAGE_ROOT / "scores" / "cache.py" in closure
    assert ws.PACKAGE_ROOT / "slam" / "runner.py" not in closure


def test_default_config_passes_checks_and_schema():
    from pathlib import Path

    from snakemake.utils import validate

    from lightning_pipe.params import schema_path

    root = Path(__file__).resolve().parents[1]
    config = yaml.safe_load((root / "config.yaml").read_text())
    validate(config, str(schema_path()))
    check_config(config)


def test_a_clid_variant_is_the_clid_block_with_its_own_keys():
    """A variant overrides only what it names; the rest is the config's clid block (not the
    schema's defaults), with the master seed."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    config = yaml.safe_load((root / "config.yaml").read_text())
    config["seed"] = 4
    config["clid"].pop("seed", None)
    config["clid"]["denoise"]["window"] = 7  # not the schema's 5
    check_config(config)
    block = clid_variant_settings(config, "paper_literal")
    assert block["model"]["head"] == "direct" and block["model"]["light_channels"] == 1
    assert block["model"]["base_channels"] == config["clid"]["model"]["base_channels"]
    assert block["denoise"]["window"] == 7  # the config's, not the schema default (5)
    assert block["seed"] == 4
    assert config["clid"]["model"]["head"] == "ambient_ratio"  # the default block untouched
    with pytest.raises(ConfigError) as err:
        clid_variant_settings(config, "nothing")
    assert err.value.key == "clid_variants.nothing"

