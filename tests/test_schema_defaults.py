# SPDX-License-Identifier: GPL-3.0-or-later
"""The config schema alone holds every default (issue 10).

Two guards instead of a list of copies that must agree: every parser of a config block,
given an empty block, yields exactly the schema's ``defaults(block)``; and no call of the
value getters passes a default of its own (an AST scan of the package), so a literal default
for a schema key cannot creep back beside a getter.
"""

from __future__ import annotations

import ast
import json
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

from lightning_pipe.errors import ConfigError
from lightning_pipe.params import (
    Params,
    defaults,
    filled,
    get_bool,
    get_choice,
    get_number,
    named_block,
    schema,
)

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "lightning_pipe"


# --------------------------------------------------------------- empty block == defaults


def test_oracle_params_and_feedback_are_the_schema_defaults():
    from lightning_pipe.oracle.baselines import FeedbackParams
    from lightning_pipe.oracle.stage_params import parse_params

    params = parse_params("{}")
    oracle = defaults("oracle")
    for key in ("feedback", "figure", "calibration"):
        assert params.data[key] == oracle[key]
    assert params.data["levels"] == defaults("levels")
    assert params.data["power"] == defaults("power")
    assert params.data["seed"] == defaults("seed") == 0
    assert "weights" not in params.data  # absent means "--weights FILE"
    assert asdict(FeedbackParams.from_mapping(None)) == oracle["feedback"]
    assert asdict(FeedbackParams()) == oracle["feedback"]
    assert FeedbackParams.from_mapping({"kp": 2}).kp == 2.0


def test_power_levels_and_vocabulary_are_the_schema_defaults():
    from lightning_pipe.levels import DEFAULT_LEVELS
    from lightning_pipe.power import DEFAULT_POWER, PowerModel
    from lightning_pipe.slam.vocabulary import VOCAB_DEFAULTS, vocab_params

    assert PowerModel.from_mapping(None).to_json() == PowerModel().to_json() == DEFAULT_POWER \
        == defaults("power")
    assert list(DEFAULT_LEVELS) == defaults("levels")
    assert vocab_params({}) == VOCAB_DEFAULTS == defaults("slam.vocabulary")


def test_scorer_and_matcher_are_the_schema_defaults():
    from lightning_pipe.scores.matching import build_matcher
    from lightning_pipe.scores.utility import build_scorer

    scores = defaults("scores")
    assert build_scorer(None).params() == scores["scorer"]
    assert build_scorer({}).params() == scores["scorer"]
    matcher = build_matcher(None, {"height": 24, "width": 32}).params()
    orb = scores["matcher"]
    assert {k: matcher[k] for k in orb} == orb
    assert matcher["max_matches"] == orb["nfeatures"]  # no schema default: nfeatures


def test_scores_command_fills_the_scores_block():
    from lightning_pipe.scores.cli import scores_params

    data = scores_params("{}").data
    assert data["batch_frames"] == defaults("scores")["batch_frames"]
    assert data["scorer"] == defaults("scores")["scorer"]
    assert data["levels"] == defaults("levels") and data["seed"] == 0
    with pytest.raises(ConfigError, match="unknown parameter"):
        scores_params('{"chunks": 2}')  # the workflow keeps chunks to itself


def test_ingest_and_simulator_params_are_the_schema_defaults():
    from lightning_pipe.formats.rosbag import Topics
    from lightning_pipe.ingest.mit import MitParams
    from lightning_pipe.ingest.sequence import SequenceParams
    from lightning_pipe.sim.params import sequence_settings, still_source
    from lightning_pipe.sim.procedural import StillSource
    from lightning_pipe.sim.writers import STATIC_LEVELS, SequenceSettings

    mit = defaults("mit")
    got = MitParams.from_json({})
    assert got == MitParams()
    assert (got.mip, got.height, got.width, got.max_scenes) == (
        mit["mip"], mit["height"], mit["width"], mit["scenes"])
    assert MitParams.from_json({"max_scenes": None}).max_scenes is None  # null: every scene

    rec = defaults("recording")
    seq = SequenceParams.from_json({})
    assert seq == SequenceParams()
    assert seq.stereo == rec["stereo"] and seq.tolerance_ns == round(
        rec["association_tolerance_ms"] * 1e6)
    assert seq.capture_level is None  # absent: the bag's level topic (never filled)
    assert Topics().to_json() == Topics.from_json(None).to_json() == rec["topics"]

    sim = defaults("sim")
    settings = sequence_settings({})
    assert settings == SequenceSettings()
    assert (settings.width, settings.height, settings.baseline_m, settings.noise) == (
        sim["width"], sim["height"], sim["baseline_m"], sim["noise"])
    assert settings.stereo == rec["stereo"] and settings.topics == Topics()
    # focal_px: absent is 0.75 * width, which is the schema's default at its default width
    assert 0.75 * sim["width"] == sim["focal_px"] and settings.focal_px is None

    for block in ("static", "mit"):
        source = still_source({}, block)
        assert source == StillSource()
        d = defaults(block)
        assert (list(source.buildings), source.building_fraction, list(source.distance_m),
                list(source.balance.share), list(source.balance.brightness)) == (
            d["buildings"], d["building_fraction"], d["distance_m"], d["share"],
            d["brightness"])
    assert list(STATIC_LEVELS) == defaults("static")["levels"]


# ------------------------------------------------------------------- no literal defaults

# getter -> how many positional arguments it takes (a further one would be a default)
_POSITIONAL = {"number": 1, "integer": 1, "boolean": 1, "string": 1, "optional_string": 1,
               "get_number": 2, "get_bool": 2}


def literal_defaults(source: str) -> list[tuple[int, str]]:
    """(line, getter) of each getter call in ``source`` that passes a default of its own."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        getter = name in _POSITIONAL or name in ("choice", "get_choice")
        keyword = getter and any(k.arg == "default" for k in node.keywords)
        if keyword or (name in _POSITIONAL and len(node.args) > _POSITIONAL[name]):
            found.append((node.lineno, name))
        elif name in ("choice", "get_choice"):
            # Params.choice(name, choices) / get_choice(params, key, choices): a string where
            # the choices go is a default (rng.choice(x, ...) takes no string there)
            at = 1 if name == "choice" else 2
            if len(node.args) > at + 1 or (
                    len(node.args) > at and isinstance(node.args[at], ast.Constant)
                    and isinstance(node.args[at].value, str)):
                found.append((node.lineno, name))
    return found


def test_the_scan_finds_a_literal_default():
    code = ("p.integer('seed', 0, minimum=0)\np.choice('name', 'orb', sorted(M))\n"
            "get_number(params, 'mip', 2, minimum=0)\nget_choice(params, 'split', 'all', C)\n"
            "p.string('device', default='cpu')\n"
            "p.integer('seed', minimum=0)\np.choice('name', sorted(M))\nrng.choice(x, size=2)\n"
            "get_number(params, 'mip', minimum=0)\nget_choice(params, 'split', C)\n")
    assert [name for _, name in literal_defaults(code)] == [
        "integer", "choice", "get_number", "get_choice", "string"]


def test_no_getter_is_called_with_a_default_of_its_own():
    offenders = [f"{path.relative_to(PACKAGE)}:{line} {name}"
                 for path in sorted(PACKAGE.rglob("*.py"))
                 for line, name in literal_defaults(path.read_text())]
    assert not offenders, ("a default beside a getter: put it in the config schema and fill "
                           f"the block from it (Params.from_schema / filled): {offenders}")


# ------------------------------------------------------------ the filling helpers themselves


def test_filled_adds_schema_defaults_only_where_absent():
    out = filled("oracle", {"feedback": {"kp": 3}}, skip=("weights",),
                 extra={"seed": "seed", "levels": "levels"})
    assert out["feedback"] == {**defaults("oracle.feedback"), "kp": 3}
    assert out["figure"] == {"insets": 5} and out["seed"] == 0
    assert "weights" not in out
    assert filled("oracle", {})["weights"] == "tuned"
    assert filled("mit", {"scenes": None})["scenes"] is None  # a given null stays
    assert filled("power", None) == defaults("power")
    assert filled("power", "bad") == "bad"  # left for the caller's check to name


def test_named_block_fills_the_branch_of_its_name():
    assert named_block("scores.scorer", None, "s").data == defaults("scores")["scorer"]
    orb = named_block("scores.matcher", {"nfeatures": 100}, "m").data
    assert orb["name"] == "orb" and orb["nfeatures"] == 100 and orb["nlevels"] == 8
    mast3r = named_block("scores.matcher", {"name": "mast3r"}, "m").data
    assert mast3r["device"] == "cuda" and mast3r["size"] == 512
    unknown = named_block("scores.matcher", {"name": "nope"}, "m")
    with pytest.raises(ConfigError, match="must be one of"):
        unknown.choice("name", ["orb", "mast3r"])


def test_a_missing_key_is_an_error_naming_it():
    p = Params({}, "scores")
    for getter in (p.number, p.integer, p.string):
        with pytest.raises(ConfigError) as info:
            getter("batch_frames")
        assert info.value.key == "scores.batch_frames" and "is required" in str(info.value)
    with pytest.raises(ConfigError, match="true or false"):
        p.boolean("noise")
    with pytest.raises(ConfigError, match="must be one of"):
        p.choice("geometry", ("fundamental", "essential"))
    with pytest.raises(ConfigError, match="is required"):
        p.levels()
    assert p.optional_string("weights") is None
    with pytest.raises(ConfigError, match="is required"):
        get_number({}, "mip")
    assert get_number({}, "max_scenes", optional=True) is None
    with pytest.raises(ConfigError, match="true or false"):
        get_bool({}, "clip")
    with pytest.raises(ConfigError, match="must be one of"):
        get_choice({}, "split", ("all", "train"))


def test_from_schema_names_keys_under_the_prefix():
    p = Params.from_schema("oracle.feedback", {"kp": -1}, "oracle.feedback")
    with pytest.raises(ConfigError) as info:
        p.number("kp", minimum=0)
    assert info.value.key == "oracle.feedback.kp"
    assert json.loads(json.dumps(p.data))["target"] == defaults("oracle.feedback")["target"]


# ------------------------------------------------------------ every key says what it does

# Keywords whose values are schemas, which the walk follows; data keywords (default, const,
# enum) hold config values, not schemas, and are not walked.
_SUBSCHEMA_KEYS = ("additionalProperties", "items", "propertyNames", "not")
_SUBSCHEMA_LISTS = ("oneOf", "anyOf", "allOf")


def undescribed_properties(root: Mapping[str, Any]) -> list[str]:
    """Paths of the property schemas in ``root`` that have no non-empty string description.

    Walks every ``properties`` block, recursively: inside ``$defs``, ``additionalProperties``,
    ``items``, ``oneOf`` (and the other keywords that hold schemas). Exempt: a property that
    is only a ``$ref`` (no other key) whose ``$defs`` target has a description, since the
    target then says what the key is; a ``$ref`` with siblings (a default) needs its own.
    """
    defs = root.get("$defs") or {}
    missing: list[str] = []

    def described(node: Mapping[str, Any]) -> bool:
        text = node.get("description")
        return isinstance(text, str) and bool(text.strip())

    def walk(node: Any, path: str) -> None:
        if not isinstance(node, Mapping):
            return
        for key, prop in (node.get("properties") or {}).items():
            where = f"{path}.{key}" if path else str(key)
            if isinstance(prop, Mapping) and not described(prop):
                target = defs.get(str(prop["$ref"]).removeprefix("#/$defs/")) \
                    if set(prop) == {"$ref"} else None
                if not (isinstance(target, Mapping) and described(target)):
                    missing.append(where)
            walk(prop, where)
        for key in _SUBSCHEMA_KEYS:
            walk(node.get(key), f"{path}[{key}]")
        for key in _SUBSCHEMA_LISTS:
            for i, option in enumerate(node.get(key) or ()):
                walk(option, f"{path}[{key}{i}]")
        for name, sub in (node.get("$defs") or {}).items():
            walk(sub, f"$defs.{name}")

    walk(root, "")
    return missing


def test_every_schema_property_has_a_description():
    # the walk itself: it reaches $defs, additionalProperties, items and oneOf, and exempts
    # only a bare $ref to a described target
    probe = {
        "properties": {
            "ok": {"type": "integer", "description": "d"},
            "bare": {"type": "integer"},
            "blank": {"type": "integer", "description": " "},
            "ref_ok": {"$ref": "#/$defs/described"},
            "ref_bare": {"$ref": "#/$defs/bare"},
            "ref_default": {"$ref": "#/$defs/described", "default": 1},
            "named": {"description": "d", "additionalProperties": {
                "properties": {"a": {"type": "string"}}}},
            "listed": {"description": "d", "items": {"properties": {"b": {"type": "string"}}}},
            "either": {"description": "d", "oneOf": [{"properties": {"c": {"const": "x"}}}]},
        },
        "$defs": {"described": {"type": "integer", "description": "d"},
                  "bare": {"type": "object", "properties": {"e": {"type": "number"}}}},
    }
    assert undescribed_properties(probe) == [
        "bare", "blank", "ref_bare", "ref_default", "named[additionalProperties].a",
        "listed[items].b", "either[oneOf0].c", "$defs.bare.e"]

    missing = undescribed_properties(schema())
    assert not missing, ("config schema keys without a description (say what the key does, "
                         f"in what unit): {missing}")
