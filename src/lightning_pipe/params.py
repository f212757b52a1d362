"""Parameters: the config schema as the one source of defaults, and the one checker of them.

The schema (``schemas/config.schema.yaml``, shipped inside the package) gives every config key
its type and its default. It lives in the package, not only beside the Snakefile, because the
stage commands need it too: a command run by hand (``lightning-pipe slam-run --params '{}'``)
must fill the same defaults the workflow fills, and a pip-installed package has no
``workflow/`` directory. The Snakefile validates the whole config against it at load, so a
typo anywhere fails at ``snakemake -n``; each command validates its ``--params`` block against
the block's sub-schema (``check_block``), so the same typo fails there too when the command is
run by hand. Both name the key (``config key 'clid.pretrain.stpes': unknown key``).

Defaults are filled from the schema in place (``default:`` of each property, recursively,
including inside a filled default), and only then validated: a default that broke its own
schema would fail here, in the tests, not in a run.

The value checkers below the schema functions (:class:`Params` for nested blocks, the
``get_*`` functions for flat mappings) check what a schema cannot say (levels that are one
of the candidates, a file that exists) and name the key the same way. They take no default:
a block is first filled from its sub-schema (:meth:`Params.from_schema`, :func:`filled`), so a
key the schema defaults is always there, and a missing key is an error ("is required"). A
default written beside a getter would be a second copy that drifts (tests/test_schema_defaults.py
scans the package for one).
"""

from __future__ import annotations

import copy
import functools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml

from lightning_pipe.errors import ConfigError

SCHEMA_RESOURCE = "schemas/config.schema.yaml"


def schema_path() -> Path:
    """The schema file on disk (the package is installed unzipped, or run from src/)."""
    return Path(str(resources.files("lightning_pipe").joinpath(SCHEMA_RESOURCE)))


@functools.cache
def _schema() -> dict[str, Any]:
    with resources.files("lightning_pipe").joinpath(SCHEMA_RESOURCE).open("r") as fh:
        # libyaml's loader where PyYAML has it: the pure-Python one took 0.33 s to parse the
        # schema, paid by every command (a SLAM run's ~5 s included) at argument parsing
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        return cast(dict[str, Any], yaml.load(fh, Loader=loader))  # noqa: S506 - a safe loader


def schema() -> dict[str, Any]:
    """A copy of the whole config schema."""
    return copy.deepcopy(_schema())


def _resolve(node: Mapping[str, Any]) -> Mapping[str, Any]:
    """Follow ``$ref: "#/$defs/x"`` (the only kind the schema uses); siblings override."""
    while "$ref" in node:
        ref = node["$ref"]
        if not ref.startswith("#/$defs/"):
            raise ValueError(f"unsupported $ref {ref}")  # pragma: no cover - schema bug
        target = _schema()["$defs"][ref[len("#/$defs/"):]]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    return node


def subschema(block: str) -> dict[str, Any]:
    """The schema of one config block by dotted path (``slam``, ``slam.orb``, ``power``)."""
    node: Mapping[str, Any] = _schema()
    for part in block.split("."):
        props = _resolve(node).get("properties", {})
        if part not in props:
            raise KeyError(f"the config schema has no block {block!r}")
        node = props[part]
    return copy.deepcopy(dict(_resolve(node)))


def _branch(node: Mapping[str, Any], value: Any) -> Mapping[str, Any] | None:
    """The ``oneOf`` branch a value belongs to: by its ``name`` (matchers, scorers)."""
    for option in node.get("oneOf", ()):
        option = _resolve(option)
        const = option.get("properties", {}).get("name", {}).get("const")
        if isinstance(value, Mapping) and const is not None and value.get("name") == const:
            return option
    return None


def fill_defaults(value: Any, node: Mapping[str, Any]) -> Any:
    """``value`` with every missing key that has a schema default filled in (a new object)."""
    node = _resolve(node)
    if "oneOf" in node:
        branch = _branch(node, value)
        return fill_defaults(value, branch) if branch is not None else copy.deepcopy(value)
    if not isinstance(value, Mapping):
        return copy.deepcopy(value)
    out = {k: copy.deepcopy(v) for k, v in value.items()}
    props = node.get("properties", {})
    for key, prop in props.items():
        prop = _resolve(prop)
        if key not in out and "default" in prop:
            out[key] = copy.deepcopy(prop["default"])
        if key in out:
            out[key] = fill_defaults(out[key], prop)
    extra = node.get("additionalProperties")
    if isinstance(extra, Mapping):
        for key in out:
            if key not in props:
                out[key] = fill_defaults(out[key], extra)
    return out


def defaults(block: str) -> Any:
    """The default value of a config block, every nested default filled (``defaults('slam')``)."""
    node = subschema(block)
    if "default" not in node:
        raise KeyError(f"config schema block {block!r} has no default")
    return fill_defaults(node["default"], node)


def _key(prefix: str, path: Iterable[Any]) -> str:
    key = prefix
    for part in path:
        key = f"{key}[{part}]" if isinstance(part, int) else (f"{key}.{part}" if key else str(part))
    return key or "config"


NAME_RULE = "letters, digits, '_', '.' and '-', starting with a letter or digit, no '..'"


def _error(error: Any, prefix: str) -> ConfigError:
    """The most specific jsonschema error as a ConfigError naming the full key."""
    import jsonschema

    path = list(error.absolute_path)
    if error.validator == "oneOf" and isinstance(error.instance, Mapping) \
            and "name" in error.instance:
        names = [_resolve(o).get("properties", {}).get("name", {}).get("const")
                 for o in error.schema["oneOf"]]
        if error.instance["name"] not in names:
            return ConfigError(_key(prefix, [*path, "name"]),
                               f"must be one of {[n for n in names if n]}, "
                               f"got {error.instance['name']!r}")
        branch = _branch(error.schema, error.instance)
        if branch is not None:
            sub = next(iter(_validator(branch).iter_errors(error.instance)), None)
            if sub is not None:
                return _error(sub, _key(prefix, path))
    if "propertyNames" in error.absolute_schema_path and isinstance(error.instance, str):
        # a bad key of a name-keyed block (sequences, online runs): name it under its block
        return ConfigError(_key(prefix, [*path, error.instance]),
                           f"bad name {error.instance!r}: use {NAME_RULE}")
    best = jsonschema.exceptions.best_match([error]) if error.context else error
    path = list(best.absolute_path)
    if best.validator == "additionalProperties" and isinstance(best.instance, Mapping):
        known = set(best.schema.get("properties", {}))
        unknown = sorted(str(k) for k in best.instance if k not in known)
        if unknown:
            return ConfigError(_key(prefix, [*path, unknown[0]]),
                               f"unknown key (known: {', '.join(sorted(known)) or 'none'})")
    if best.validator in ("pattern", "not") and isinstance(best.instance, str):
        return ConfigError(_key(prefix, path), f"bad name {best.instance!r}: use {NAME_RULE}")
    return ConfigError(_key(prefix, path), best.message)


def _validator(node: Mapping[str, Any]) -> Any:
    import jsonschema

    full = {**node, "$defs": _schema()["$defs"]}
    return jsonschema.Draft202012Validator(full)


def validate(value: Any, node: Mapping[str, Any], prefix: str = "") -> Any:
    """Fill defaults, then validate; the first error (by path) as a ConfigError naming the key."""
    filled = fill_defaults(value, node)
    errors = sorted(_validator(node).iter_errors(filled),
                    key=lambda e: [str(p) for p in e.absolute_path])
    if errors:
        raise _error(errors[0], prefix)
    return filled


def validate_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """The whole config checked against the schema, with every default filled in."""
    if not isinstance(config, Mapping):
        raise ConfigError("config", f"must be a mapping, got {type(config).__name__}")
    return cast(dict[str, Any], validate(dict(config), _schema(), ""))


def check_block(block: str, raw: Mapping[str, Any] | None, *, prefix: str | None = None,
                extra: Mapping[str, str] | None = None) -> dict[str, Any]:
    """One stage's ``--params`` block checked against its sub-schema, defaults filled.

    ``extra`` adds top-level keys the workflow passes along with the block
    (``{"levels": "levels", "seed": "seed", "power": "power"}``: key -> schema block), each
    checked and defaulted by its own schema. Keys the block does not know are refused.
    """
    node = subschema(block)
    if extra:
        props = dict(node.get("properties", {}))
        for key, source in extra.items():
            props[key] = subschema(source)
        node = {**node, "properties": props}
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(prefix if prefix is not None else block,
                          f"must be a mapping, got {type(raw).__name__}")
    return cast(dict[str, Any], validate(dict(raw), node, block if prefix is None else prefix))


def filled(block: str, raw: Mapping[str, Any] | None, *,
           extra: Mapping[str, str] | None = None,
           skip: Iterable[str] = ()) -> dict[str, Any]:
    """``raw`` with the schema defaults of ``block`` (and of ``extra`` keys) filled in, unchecked.

    For the parsers that check values themselves (:class:`Params`): the defaults come from the
    schema, the messages stay theirs. ``extra`` maps top-level keys the workflow passes along
    with the block to their schema block (``{"levels": "levels", "seed": "seed"}``); ``skip``
    names keys whose absence means something (the oracle's ``weights``: "give --weights").
    A value that is not a mapping is returned as given, for the caller's check to name it.
    """
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        return cast(dict[str, Any], raw)
    node = subschema(block)
    skipped = set(skip)
    props = {k: v for k, v in node.get("properties", {}).items() if k not in skipped}
    for key, source in (extra or {}).items():
        props[key] = subschema(source)
    return cast(dict[str, Any], fill_defaults(dict(raw), {**node, "properties": props}))


def parse_json_object(text: str | None, key: str = "params") -> dict[str, Any]:
    """A JSON object from the command line (empty when absent); ConfigError naming ``key``."""
    if text is None or not text.strip():
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(key, f"not valid JSON ({exc})") from exc
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(key, f"must be a JSON object, got {type(value).__name__}")
    return value


def parse_params(text: str | None, allowed: set[str]) -> dict[str, Any]:
    """Parse ``--params``; refuse non-objects and unknown keys (typos must not pass silently)."""
    params = parse_json_object(text)
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise ConfigError(unknown[0], f"unknown parameter; known: {sorted(allowed)}")
    return params


def get_number(params: Mapping[str, Any], key: str, *, minimum: float | None = None,
               maximum: float | None = None, integer: bool = False, strict_min: bool = False,
               optional: bool = False) -> Any:
    """A numeric parameter; absent or None is None when ``optional``, else an error."""
    value = params.get(key)
    if value is None:
        if optional:
            return None
        raise ConfigError(key, "is required")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(key, f"must be a number, got {value!r}")
    if integer and (not float(value).is_integer()):
        raise ConfigError(key, f"must be an integer, got {value!r}")
    if not math.isfinite(float(value)):
        raise ConfigError(key, f"must be finite, got {value!r}")
    if minimum is not None and (value < minimum or (strict_min and value == minimum)):
        raise ConfigError(key, f"must be {'>' if strict_min else '>='} {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ConfigError(key, f"must be <= {maximum}, got {value!r}")
    return int(value) if integer else float(value)


def get_bool(params: Mapping[str, Any], key: str) -> bool:
    value = params.get(key)
    if not isinstance(value, bool):
        raise ConfigError(key, f"must be true or false, got {value!r}")
    return value


def get_choice(params: Mapping[str, Any], key: str, choices: tuple[str, ...]) -> str:
    value = params.get(key)
    if value not in choices:
        raise ConfigError(key, f"must be one of {list(choices)}, got {value!r}")
    return str(value)


SENSOR_FIELDS = ("bit_depth", "black_level", "white_level", "full_well_e", "read_noise_e")


def sensor_overrides(params: Mapping[str, Any], key: str = "sensor") -> dict[str, float]:
    """The ``sensor`` parameter: a partial mapping of SensorModel fields given by the user."""
    block = params.get(key)
    if block is None:
        return {}
    if not isinstance(block, dict):
        raise ConfigError(key, f"must be a mapping of sensor fields, got {block!r}")
    out: dict[str, float] = {}
    for name, value in block.items():
        if name not in SENSOR_FIELDS:
            raise ConfigError(f"{key}.{name}", f"unknown sensor field; known: {list(SENSOR_FIELDS)}"
                                               " (the CFA comes from the data)")
        integer = name in ("bit_depth", "black_level", "white_level")
        label = f"{key}.{name}"
        out[name] = get_number({label: value}, label, minimum=0, integer=integer)
    return out


class Params:
    """Typed, key-naming access to one block of parameters."""

    def __init__(self, data: Mapping[str, Any] | None, prefix: str):
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(prefix, f"must be a mapping, got {data!r}")
        self.data = dict(data)
        self.prefix = prefix

    @classmethod
    def from_schema(cls, block: str, data: Mapping[str, Any] | None, prefix: str | None = None, *,
                    known: Iterable[str] | None = None, extra: Mapping[str, str] | None = None,
                    skip: Iterable[str] = ()) -> Params:
        """``data`` over the schema defaults of ``block`` (see :func:`filled`), keys named
        under ``prefix`` (default: the block's dotted path). ``known``: the keys the caller
        accepts; any other in ``data`` is refused, before the defaults are filled in."""
        given = cls(data, block if prefix is None else prefix)
        if known is not None:
            given.check_known(known)
        return cls(filled(block, given.data, extra=extra, skip=skip), given.prefix)

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def check_known(self, allowed: Iterable[str]) -> None:
        allowed = set(allowed)
        unknown = sorted(set(self.data) - allowed)
        if unknown:
            raise ConfigError(self.key(unknown[0]), f"unknown parameter; known: {sorted(allowed)}")

    def number(self, name: str, *, minimum: float | None = None,
               maximum: float | None = None, strict_min: bool = False) -> float:
        value = self.data.get(name)
        if value is None:
            raise ConfigError(self.key(name), "is required")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(self.key(name), f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(self.key(name), f"must be finite, got {value!r}")
        if minimum is not None and (value < minimum or (strict_min and value == minimum)):
            raise ConfigError(self.key(name),
                              f"must be {'>' if strict_min else '>='} {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise ConfigError(self.key(name), f"must be <= {maximum}, got {value!r}")
        return value

    def integer(self, name: str, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        value = self.number(name, minimum=minimum, maximum=maximum)
        if not value.is_integer():
            raise ConfigError(self.key(name), f"must be an integer, got {self.data.get(name)!r}")
        return int(value)

    def boolean(self, name: str) -> bool:
        value = self.data.get(name)
        if not isinstance(value, bool):
            raise ConfigError(self.key(name), f"must be true or false, got {value!r}")
        return value

    def choice(self, name: str, choices: Sequence[str]) -> str:
        value = self.data.get(name)
        if value not in choices:
            raise ConfigError(self.key(name), f"must be one of {list(choices)}, got {value!r}")
        return str(value)

    def string(self, name: str) -> str:
        value = self.data.get(name)
        if not isinstance(value, str):
            raise ConfigError(self.key(name), "is required" if value is None
                              else f"must be a string, got {value!r}")
        return value

    def optional_string(self, name: str) -> str | None:
        """A string whose schema default is null (absent is None too)."""
        value = self.data.get(name)
        if value is not None and not isinstance(value, str):
            raise ConfigError(self.key(name), f"must be a string, got {value!r}")
        return value

    def block(self, name: str) -> Params:
        return Params(self.data.get(name), self.key(name))

    def levels(self, name: str = "levels") -> np.ndarray:
        """Candidate light levels: strictly increasing numbers in [0, 1], at least two."""
        value = self.data.get(name)
        if value is None:
            raise ConfigError(self.key(name), "is required")
        if not isinstance(value, list | tuple) or len(value) < 2 or any(
                isinstance(v, bool) or not isinstance(v, int | float) for v in value):
            raise ConfigError(self.key(name), f"must be a list of at least two numbers, got {value!r}")
        arr = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > 1:
            raise ConfigError(self.key(name), f"levels must lie in [0, 1], got {value!r}")
        if np.any(np.diff(arr) <= 0):
            raise ConfigError(self.key(name), f"levels must be strictly increasing, got {value!r}")
        return arr.astype(np.float32)


def named_block(block: str, spec: Any, key: str) -> Params:
    """A ``{name: ..., <its parameters>}`` block (scorer, matcher) over its schema defaults.

    Absent, it is the schema's default (``{name: stability}``); without ``name``, the default's
    name; then the defaults of the ``oneOf`` branch of that name are filled in. An unknown name
    is left for :meth:`Params.choice` to refuse, naming the choices.
    """
    node = subschema(block)
    if spec is None:
        spec = node["default"]
    if isinstance(spec, Mapping) and "name" not in spec:
        spec = {"name": node["default"]["name"], **spec}
    return Params(fill_defaults(spec, node), key)
