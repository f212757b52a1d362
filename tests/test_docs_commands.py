"""The snakemake commands the docs tell a reader to type must parse the way they read.

Snakemake's ``--configfile`` takes one or more values, so a target written after it
(``--configfile config/paper.yaml results/tables``) is read as a second config file and the
run stops with ``IsADirectoryError``. The README and config/paper.yaml printed that order
until the first end-to-end attempt of the paper-scale job; this test keeps it out.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [
    "README.md",
    "config/paper.yaml",
    *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")),
]
# Options of snakemake that take several values: a bare word after their value is swallowed.
MULTI_VALUE_OPTIONS = ("--configfile", "--configfiles", "--config", "-C")


def words_swallowed(command: str) -> list[str]:
    """The words a multi-value option would take as extra values (targets the writer meant).

    Everything after the option's first value up to the next option or ``--`` counts.
    """
    words = command.split()
    swallowed: list[str] = []
    for position, word in enumerate(words):
        if word not in MULTI_VALUE_OPTIONS:
            continue
        for extra in words[position + 2 :]:
            if extra.startswith("-") or extra in ("#", "|", "&&", ";"):
                break
            if word in ("--config", "-C") and "=" in extra:
                continue  # a further key=value pair: what --config is meant to take
            swallowed.append(extra)
    return swallowed


def snakemake_commands(text: str) -> list[str]:
    """Commands of ``text`` that run snakemake with a config option.

    Lines of fenced code blocks (their trailing ``#`` comments cut off), inline code spans
    outside them, and ``#`` comment lines (a YAML file's header).
    """
    fenced = re.findall(r"```[^\n]*\n(.*?)```", text, flags=re.DOTALL)
    prose = re.sub(r"```.*?```", " ", text, flags=re.DOTALL)
    lines = [line.split(" #")[0] for block in fenced for line in block.splitlines()]
    spans = re.findall(r"`([^`]*snakemake[^`]*)`", prose.replace("\n", " "))
    comments = [line.lstrip("# ") for line in prose.splitlines() if line.lstrip().startswith("#")]
    candidates = [c for c in lines + spans + comments if "snakemake" in c]
    return [c for c in candidates if any(option in c.split() for option in MULTI_VALUE_OPTIONS)]


def test_words_swallowed_finds_a_target_after_configfile():
    assert words_swallowed("snakemake --cores 2 --configfile c.yaml results/tables") == [
        "results/tables"
    ]
    assert words_swallowed("snakemake --cores 2 results/tables --configfile c.yaml") == []
    assert words_swallowed("snakemake --configfile c.yaml -- results/tables") == []
    assert words_swallowed("snakemake -n --configfile c.yaml -p") == []
    assert words_swallowed("snakemake --config a=1 b=2 results/tables") == ["results/tables"]


@pytest.mark.parametrize("document", DOCUMENTS)
def test_documented_commands_keep_targets_out_of_configfile(document):
    text = (ROOT / document).read_text(encoding="utf-8")
    for command in snakemake_commands(text):
        assert words_swallowed(command) == [], f"{document}: {command!r}"
