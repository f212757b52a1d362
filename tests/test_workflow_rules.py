"""The rule files: no value reaches a shell line unquoted, and artefact paths are written once.

Paths and names come from the config (a recorded bag's path, a scenario, an online run's
name); a space breaks the job and ``$(...)`` runs. Every ``{field}`` of a shell line is
therefore ``{field:q}``, except the few params that hold several arguments and quote each
word themselves (``shell_words`` in common.smk), listed here.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

RULES = Path(__file__).resolve().parents[1] / "workflow" / "rules"
# (rule, field): params built with shell_words() (each word shlex-quoted), or a constant flag.
PREQUOTED = {
    ("policy_tuples", "params.sequences"),
    ("relight_eval", "params.sequences"),
    ("clid_variants", "params.tables"),
    ("tune_worker", "params.sequences"),
    ("tune_best", "params.sequences"),
    ("online_run", "params.controller"),
    ("online_figure", "params.traces"),
    ("tables", "params.ilc"),
    ("slam_relit", "params.rendered"),
    ("slam_real", "params.rendered"),
}
SAFE = {"threads"}  # an integer Snakemake sets
FIELD = re.compile(r"(?<!\{)\{([^{}]+)\}(?!\})")
RULE = re.compile(r"^(?:rule (\w+)|use rule \w+ as (\w+)(?: with)?):")


def _shell_fields() -> list[tuple[str, str, str, int]]:
    """(file, rule, field, line) of every ``{field}`` in a shell: block."""
    out = []
    for smk in sorted(RULES.glob("*.smk")):
        rule, in_shell = None, False
        for n, line in enumerate(smk.read_text().splitlines(), 1):
            if m := RULE.match(line):
                rule, in_shell = m.group(1) or m.group(2), False
            elif line.strip() == "shell:":
                in_shell = True
            elif in_shell and line.strip().startswith('"'):
                out += [(smk.name, rule, f, n) for f in FIELD.findall(line)]
            elif in_shell and line.strip():
                in_shell = False
    return out


def test_the_rule_files_have_shell_lines():
    assert len({rule for _, rule, _, _ in _shell_fields()}) >= 25


def test_every_shell_field_is_quoted():
    bad = [f"{file}:{n} rule {rule}: {{{field}}}" for file, rule, field, n in _shell_fields()
           if not field.endswith(":q") and field not in SAFE and (rule, field) not in PREQUOTED]
    assert not bad, "unquoted shell fields (use {x:q}):\n" + "\n".join(bad)


@pytest.mark.parametrize("entry", sorted(PREQUOTED))
def test_every_prequoted_field_is_still_used(entry):
    assert entry in {(rule, field) for _, rule, field, _ in _shell_fields()}


def test_artefact_paths_are_written_once():
    """Outside the PATHS block of common.smk no rule file spells a results/ or data/ path."""
    spelled = re.compile(r"""["'](?:results|data)/""")
    bad = []
    for smk in sorted(RULES.glob("*.smk")):
        text = smk.read_text()
        if smk.name == "common.smk":
            start = text.index("PATHS = SimpleNamespace(")
            text = text[:start] + text[text.index("\n)\n", start):]
        bad += [f"{smk.name}: {line.strip()}" for line in text.splitlines()
                if spelled.search(line)]
    assert not bad, "paths spelled outside PATHS:\n" + "\n".join(bad)
