"""The train/eval split of the shipped configs is explicit and leak-free: evaluation
sequences and online runs come from buildings (scenarios) that no training sequence uses."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _buildings(cfg, role):
    return {s["scenario"] for s in cfg["sequences"].values()
            if s.get("source") == "sim" and s["role"] == role}


@pytest.mark.parametrize("name", ["config.yaml", "config/paper.yaml"])
def test_held_out_buildings_are_not_trained_on(name):
    cfg = yaml.safe_load((ROOT / name).read_text())
    train = _buildings(cfg, "train")
    held_out = _buildings(cfg, "eval") | {r["scenario"] for r in
                                          cfg["policy"]["online"]["runs"].values()}
    assert train and held_out
    assert not train & held_out, f"{name}: trained and held out: {sorted(train & held_out)}"
    clid = set(cfg["static"].get("buildings", [])) | set(cfg["mit"].get("buildings", []))
    assert not clid & held_out, f"{name}: CLID stills from held-out buildings {clid & held_out}"


def test_paper_config_has_the_paper_scale():
    cfg = yaml.safe_load((ROOT / "config/paper.yaml").read_text())
    roles = [s["role"] for s in cfg["sequences"].values()]
    assert len(roles) == 10 and roles.count("eval") >= 5
    assert len(cfg["policy"]["online"]["runs"]) == 3
    assert cfg["slam"]["repeats"] >= 5 and cfg["slam"]["sweep_repeats"] >= 2
    assert cfg["tuning"]["trials"] >= 40 and cfg["tuning"]["slam_repeats"] >= 3
