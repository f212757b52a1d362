"""Config checks beyond the schema, recording names and stage code versions."""

import copy

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from lightning_pipe.errors import ConfigError
from lightning_pipe.workflow_support import (
    check_config,
    code_version,
    level_tag,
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


def test_code_version_changes_with_the_code(tmp_path, monkeypatch):
    import lightning_pipe.workflow_support as ws

    (tmp_path / "stage").mkdir()
    (tmp_path / "stage" / "a.py").write_text("x = 1\n")
    for name in ws.SHARED_MODULES:
        (tmp_path / name).write_text("")
    monkeypatch.setattr(ws, "PACKAGE_ROOT", tmp_path)
    before = code_version("stage")
    assert code_version("stage") == before
    (tmp_path / "stage" / "a.py").write_text("x = 2\n")
    assert code_version("stage") != before


def test_default_config_passes_checks_and_schema():
    from pathlib import Path

    from snakemake.utils import validate

    from lightning_pipe.params import schema_path

    root = Path(__file__).resolve().parents[1]
    config = yaml.safe_load((root / "config.yaml").read_text())
    validate(config, str(schema_path()))
    check_config(config)
