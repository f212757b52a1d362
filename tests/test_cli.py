"""The dispatcher's registration: every stage registers, none is skipped, options agree."""

from __future__ import annotations

import argparse
import sys
import types

import pytest

from lightning_pipe import cli


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_every_stage_registers_commands():
    names = set(_commands())
    for stage in ("simulate-sequence", "ingest-sequence", "relight", "scores", "oracle",
                  "slam-run", "evaluate-condition", "tune-worker", "policy-train", "tables"):
        assert stage in names


def test_a_stage_that_fails_to_import_is_an_error(monkeypatch):
    broken = types.ModuleType("lightning_pipe.broken_stage")  # imports, but has no register()
    monkeypatch.setattr(cli, "STAGE_MODULES", (*cli.STAGE_MODULES, "lightning_pipe.no_such_stage"))
    with pytest.raises(ModuleNotFoundError):
        cli.build_parser()
    monkeypatch.setitem(sys.modules, "lightning_pipe.broken_stage", broken)
    monkeypatch.setattr(cli, "STAGE_MODULES", ("lightning_pipe.broken_stage",))
    with pytest.raises(AttributeError):
        cli.build_parser()


def test_output_files_are_named_out_everywhere():
    bad = [f"{name}: {opt}" for name, p in _commands().items() for a in p._actions
           for opt in a.option_strings if opt == "--output"]
    assert not bad


def test_torch_threads_are_set_for_the_torch_stages_only():
    commands = _commands()
    for name in ("relight", "relight-eval", "clid-train", "policy-train", "rollout"):
        assert commands[name].get_default("uses_torch") is True, name
    for name in ("oracle", "scores", "slam-run", "tables"):
        assert commands[name].get_default("uses_torch") is None, name
