"""The layer rule of docs/architecture.md, checked on the source (imports read with ast).

Ground floor: the top-level modules and ``formats/``; they import no stage. Stages: the
subpackages below; a stage imports the ground floor and itself, and a sibling only along an
edge listed here, where the data really flows that way. The roof (``cli.py``) may import
anything. Every listed edge must still be used, so the list cannot drift from the code.
"""

from __future__ import annotations

import pytest

from lightning_pipe.import_graph import PACKAGE_ROOT, imported_modules, module_name

STAGES = ("ingest", "sim", "clid", "scores", "oracle", "policy", "slam", "evaluation", "tuning",
          "report")
# The roof: the command line and the workflow's glue (workflow_support checks scenario names
# at config load, so it reads the simulator's registry).
ROOF = {"lightning_pipe.cli", "lightning_pipe.workflow_support"}

# (importing stage, imported module or package): why the data flows that way.
ALLOWED = {
    ("policy", "lightning_pipe.clid.model"): "the policy's image encoder is CLID's encoder",
    ("policy", "lightning_pipe.clid.config"): "… built from CLID's model config",
    ("policy", "lightning_pipe.clid.checkpoint"): "… initialised from CLID's trained weights",
    ("policy", "lightning_pipe.oracle"): "the policy learns the oracle's schedules and is scored "
                                         "with the oracle's energy",
    ("policy", "lightning_pipe.scores.cache"): "… whose terms come from the score cache",
    ("policy", "lightning_pipe.sim.robot"): "online runs drive the simulated robot in closed loop",
    ("policy", "lightning_pipe.sim.params"): "… with the simulator's checked settings",
    ("policy", "lightning_pipe.sim.writers"): "… and its sequence settings",
    ("oracle", "lightning_pipe.scores.cache"): "the oracle's energy is read from the score cache",
    ("oracle", "lightning_pipe.evaluation.metrics"): "its tracking risk counts the training "
                                                     "sweep's tracked frames as evaluation does",
    ("oracle", "lightning_pipe.evaluation.aggregate"): "… reading the sweep runs' states",
    ("report", "lightning_pipe.evaluation.aggregate"): "the tables print the evaluation's rows",
    ("tuning", "lightning_pipe.oracle.solve"): "a tuning trial solves the oracle for its weights",
    ("tuning", "lightning_pipe.oracle.energy"): "… with the oracle's energy",
    ("tuning", "lightning_pipe.scores.cache"): "… from the score cache",
    ("tuning", "lightning_pipe.slam.runner"): "… runs SLAM on the schedule",
    ("tuning", "lightning_pipe.slam.sources"): "… on the frames that schedule selects",
    ("tuning", "lightning_pipe.slam.settings"): "… with the SLAM settings",
    ("tuning", "lightning_pipe.evaluation.aggregate"): "… and scores the run as the evaluation does",
}
# The one capture model (lightning_pipe/capture.py) replaced scores/capture.py's use by the
# oracle's baselines and the policy's data: no pending edges remain.
PENDING_CAPTURE: set[tuple[str, str]] = set()


def _modules() -> dict[str, set[str]]:
    return {module_name(p): imported_modules(p) for p in sorted(PACKAGE_ROOT.rglob("*.py"))}


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in STAGES else None


def _covered(stage: str, target: str, edges: set[tuple[str, str]]) -> tuple[str, str] | None:
    for s, allowed in edges:
        if s == stage and (target == allowed or target.startswith(allowed + ".")):
            return s, allowed
    return None


def _sideways() -> list[tuple[str, str, str]]:
    """(module, its stage, imported module of another stage) for every cross-stage import."""
    out = []
    for module, imports in _modules().items():
        stage = _stage(module)
        for target in imports:
            other = _stage(target)
            if stage and other and other != stage:
                out.append((module, stage, target))
    return out


def test_every_module_is_in_a_layer():
    for module in _modules():
        parts = module.split(".")
        assert (module in ROOF or len(parts) <= 2 or parts[1] in (*STAGES, "formats")), module


def test_the_ground_floor_imports_no_stage():
    for module, imports in _modules().items():
        if module in ROOF or _stage(module):
            continue
        stages = sorted(t for t in imports if _stage(t))
        assert not stages, f"ground-floor {module} imports stage modules {stages}"


def test_a_stage_imports_a_sibling_only_along_the_data():
    edges = set(ALLOWED) | PENDING_CAPTURE
    bad = [f"{m} -> {t}" for m, s, t in _sideways() if not _covered(s, t, edges)]
    assert not bad, "sideways imports outside docs/architecture.md's edges:\n" + "\n".join(bad)


def test_the_allowed_stage_graph_has_no_cycle():
    graph: dict[str, set[str]] = {}
    for stage, target in set(ALLOWED) | PENDING_CAPTURE:
        graph.setdefault(stage, set()).add(target.split(".")[1])
    state: dict[str, int] = {}

    def visit(node: str) -> None:
        assert state.get(node) != 1, f"cycle through {node}"
        if state.get(node) == 2:
            return
        state[node] = 1
        for nxt in graph.get(node, ()):
            visit(nxt)
        state[node] = 2

    for node in list(graph):
        visit(node)


@pytest.mark.parametrize("edge", sorted(set(ALLOWED) | PENDING_CAPTURE))
def test_every_allowed_edge_is_still_used(edge):
    used = {_covered(s, t, {edge}) for _, s, t in _sideways()}
    assert edge in used, f"{edge} is no longer imported: remove it from the list and the docs"


def test_docs_list_every_allowed_edge():
    from pathlib import Path

    docs = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    rows = [line.strip().split("|") for line in docs.splitlines() if line.strip().startswith("| ")]
    for stage, target in ALLOWED:
        short = f"`{target.removeprefix('lightning_pipe.')}`"
        assert any(r[1].strip() == stage and short in r[2] for r in rows), \
            f"{stage} -> {short} is not in the table of docs/architecture.md"
