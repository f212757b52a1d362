# SPDX-License-Identifier: GPL-3.0-or-later
"""Procedural stills: ambient-share spread, determinism, and the building split."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.sim.procedural import (
    LightBalance,
    StillSource,
    ambient_share,
    balance,
    forbidden_buildings,
    leaked_buildings,
    luminance,
    procedural_room,
    share_summary,
    still_views,
)
from lightning_pipe.stills import building_of

ROOT = Path(__file__).resolve().parents[1]


def test_share_spans_three_decades_and_both_extremes():
    shares = [ambient_share(a, s) for _, a, s in still_views(60, 0, 32, 24, "static")]
    summary = share_summary(shares)
    assert summary["below_1pct"] > 0 and summary["above_95pct"] > 0
    assert summary["p0"] < 0.01 and summary["p100"] > 0.95 and summary["decades"] >= 3


def test_stills_are_deterministic_finite_and_named_by_building():
    source = StillSource(buildings=("darklab",), building_fraction=0.5)
    first = list(still_views(6, 3, 32, 24, "mit", source))
    again = list(still_views(6, 3, 32, 24, "mit", source))
    for (n1, a1, s1), (n2, a2, s2) in zip(first, again, strict=True):
        assert n1 == n2 and np.array_equal(a1, a2) and np.array_equal(s1, s2)
        assert np.isfinite(a1).all() and np.isfinite(s1).all() and a1.min() >= 0 and s1.min() >= 0
    assert {building_of(n) for n, _, _ in first} <= {"darklab", "procedural"}


def test_procedural_rooms_differ_and_hold_glossy_and_bright_surfaces():
    rng = np.random.default_rng(0)
    rooms = [procedural_room(f"r{i}", rng) for i in range(12)]
    assert len({len(r.quads) for r in rooms}) > 3
    assert any(m.specular >= 0.3 for r in rooms for m in r.materials.values())
    assert any(m.emission_nits >= 500 for r in rooms for m in r.materials.values())


@settings(max_examples=30, deadline=None)
@given(st.floats(0.01, 0.9), st.floats(0.05, 0.9), st.integers(0, 2**16))
def test_balance_hits_the_drawn_share_and_keeps_superposition(a0, s0, seed):
    rng = np.random.default_rng(seed)
    ambient = (a0 * rng.uniform(0.2, 1.0, (8, 8, 3))).astype(np.float32)
    light = (s0 * rng.uniform(0.2, 1.0, (8, 8, 3))).astype(np.float32)
    spec = LightBalance(share=(0.01, 0.99), brightness=(0.1, 0.2))
    a, s = balance(ambient, light, rng, spec)
    assert 0.01 - 1e-4 <= ambient_share(a, s) <= 0.99 + 1e-4
    # Each part is only rescaled: the per-pixel structure of A and S is untouched.
    assert np.allclose(a / a.max(), ambient / ambient.max(), rtol=1e-4)
    assert np.allclose(s / s.max(), light / light.max(), rtol=1e-4)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.01, 0.9), st.floats(0.05, 0.9), st.integers(0, 2**16))
def test_calibrated_balance_keeps_the_robots_light_and_scales_only_the_ambient(a0, s0, seed):
    """calibrated photometry: S stays as rendered (the robot's LED at its fixed exposure), so
    the still's brightness at a level says how much ambient there is; A takes a drawn share,
    and only one the fixed exposure records within the brightness window."""
    rng = np.random.default_rng(seed)
    ambient = (a0 * rng.uniform(0.2, 1.0, (8, 8, 3))).astype(np.float32)
    light = (s0 * rng.uniform(0.2, 1.0, (8, 8, 3))).astype(np.float32)
    spec = LightBalance(share=(0.01, 0.99), brightness=(0.1, 0.4), photometry="calibrated")
    out = balance(ambient, light, np.random.default_rng(seed), spec)
    led = float(np.median(luminance(light) * 0.5))
    if led > 0.4:  # the LED alone is brighter than the exposure's range: no share fits
        assert out is None
        return
    if out is None:  # no draw of 20 landed in the window: only where the window is narrow
        return
    a, s = out
    assert np.array_equal(s, light)
    assert np.allclose(a / a.max(), ambient / ambient.max(), rtol=1e-4)
    assert 0.01 - 1e-4 <= ambient_share(a, s) <= 0.99 + 1e-4
    assert 0.1 <= float(np.median(luminance(a) + 0.5 * luminance(s))) <= 0.4


def test_calibrated_balance_draws_shares_across_the_window():
    """A dim LED view takes shares from a few per cent to most of the light; a bright one
    only low shares, as the fixed exposure allows."""
    flat = np.full((8, 8, 3), 0.1, np.float32)
    spec = LightBalance(share=(0.003, 0.985), brightness=(0.02, 0.5), photometry="calibrated")

    def shares(light_scale: float) -> list[float]:
        out = [balance(flat, flat * light_scale, np.random.default_rng(i), spec) for i in range(60)]
        return [ambient_share(*o) for o in out if o is not None]

    dim, bright = shares(1.0), shares(7.0)  # the LED alone: median luminance 0.05 and 0.35
    assert len(dim) == 60 and min(dim) < 0.05 and max(dim) > 0.8
    assert bright and max(bright) < 0.35


def test_balance_refuses_an_unknown_photometry():
    with pytest.raises(ValueError, match="photometry"):
        LightBalance(photometry="auto")


def test_still_source_refuses_an_unknown_photometry_naming_the_key():
    from lightning_pipe.errors import ConfigError
    from lightning_pipe.sim.params import still_source

    assert still_source({"photometry": "calibrated"}).balance.photometry == "calibrated"
    assert still_source({}).balance.photometry == "relative"
    with pytest.raises(ConfigError) as info:
        still_source({"photometry": "auto"})
    assert info.value.key == "photometry"


def test_still_source_refuses_unknown_viewpoints_naming_the_key():
    from lightning_pipe.errors import ConfigError
    from lightning_pipe.sim.params import still_source

    assert still_source({}).viewpoints == "surface"
    assert still_source({"viewpoints": "robot"}).viewpoints == "robot"
    with pytest.raises(ConfigError) as info:
        still_source({"viewpoints": "drone"})
    assert info.value.key == "viewpoints"
    with pytest.raises(ValueError, match="viewpoints"):
        StillSource(viewpoints="drone")


def _pitch_deg(pose: np.ndarray) -> float:
    return float(np.degrees(np.arcsin(pose[2, 2])))


def test_robot_viewpoints_sit_at_the_robot_cameras_height_and_pitch():
    from lightning_pipe.sim.viewpoints import RobotSampling, sample_robot_viewpoint

    sampling = RobotSampling()
    rng = np.random.default_rng(4)
    for i in range(6):
        room = procedural_room(f"r{i}", rng)
        pose = sample_robot_viewpoint(room, rng)
        floor = min(z.lo[2] for z in room.zones if z.contains(pose[:3, 3]))
        assert sampling.height_m[0] <= pose[2, 3] - floor <= sampling.height_m[1]
        assert sampling.pitch_deg[0] - 1e-6 <= _pitch_deg(pose) <= sampling.pitch_deg[1] + 1e-6
        assert room.inside_free_space(pose[:3, 3], clearance=sampling.clearance_m)


def test_robot_viewpoints_in_a_building_follow_its_path():
    from lightning_pipe.sim.scenarios import build_scenario
    from lightning_pipe.sim.viewpoints import RobotSampling, sample_robot_viewpoint

    scenario = build_scenario("darklab", 0)
    path = scenario.trajectory().matrices
    sampling = RobotSampling()
    rng = np.random.default_rng(1)
    for _ in range(5):
        pose = sample_robot_viewpoint(scenario.scene, rng, path)
        offsets = np.abs(path[:, :3, 3] - pose[:3, 3])
        near = (offsets[:, :2].max(axis=1) <= sampling.path_shift_m + 1e-9) & (offsets[:, 2] < 1e-9)
        assert near.any()


def test_robot_stills_are_deterministic_and_named_by_building():
    source = StillSource(buildings=("darklab",), building_fraction=0.5, viewpoints="robot",
                         balance=LightBalance(photometry="calibrated", brightness=(0.02, 0.5)))
    first = list(still_views(4, 2, 32, 24, "static", source))
    again = list(still_views(4, 2, 32, 24, "static", source))
    for (n1, a1, s1), (n2, a2, s2) in zip(first, again, strict=True):
        assert n1 == n2 and np.array_equal(a1, a2) and np.array_equal(s1, s2)
        assert 0.02 <= float(np.median(luminance(a1) + 0.5 * luminance(s1))) <= 0.5


def test_balance_refuses_views_without_onboard_light():
    z = np.zeros((4, 4, 3), np.float32)
    assert balance(np.ones_like(z), z, np.random.default_rng(0)) is None


@pytest.mark.parametrize("name", ["config.yaml", "config/test.yaml"])
def test_shipped_configs_keep_training_stills_out_of_eval_buildings(name):
    config = yaml.safe_load((ROOT / name).read_text())
    assert leaked_buildings(config) == []
    if name == "config.yaml":  # the default eval and online buildings are known
        assert {"office_loop", "tunnel_in", "kitchen_loop", "dark_hall"} <= forbidden_buildings(config)


def test_a_leaking_config_is_detected():
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    config["static"]["buildings"] = ["darklab", "office_loop"]
    config["mit"]["buildings"] = ["kitchen_loop"]
    assert leaked_buildings(config) == ["kitchen_loop", "office_loop"]


def test_simulated_static_scenes_come_only_from_allowed_buildings(tmp_path: Path):
    import json

    from lightning_pipe.cli import main

    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    keys = ("buildings", "building_fraction", "share")
    params = {k: config["static"][k] for k in keys if k in config["static"]}
    params["levels"] = [0.0, 0.5]
    root = tmp_path / "static"
    assert main(["simulate-static", "--out", str(root), "--count", "8", "--width", "32",
                 "--height", "24", "--params", json.dumps(params)]) == 0
    manifest = json.loads((root / "manifest.json").read_text())
    used = {building_of(s) for s in manifest["scenes"]}
    assert used.isdisjoint(forbidden_buildings(config)) and "procedural" in used
    assert set(manifest["ambient_share_50"]) == set(manifest["scenes"])


def test_the_workflow_check_refuses_a_leaking_config():
    from lightning_pipe.errors import ConfigError
    from lightning_pipe.sim.procedural import check_building_split, source_params

    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    check_building_split(config)
    assert source_params(config["static"])["buildings"] == config["static"]["buildings"]
    config["static"]["buildings"] = ["tunnel_in"]
    with pytest.raises(ConfigError, match="tunnel_in"):
        check_building_split(config)
