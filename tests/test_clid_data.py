"""CLID parameters, training data tables, the held-out split and the batch sampler."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fixtures.clid import write_mit_table, write_static_table
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.clid.config import DEFAULTS, parse_params
from lightning_pipe.clid.data import BatchSampler, load_mit_pairs, load_static, split_scenes
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.store import ArraySpec, TensorTableWriter

H, W = 24, 32


# ------------------------------------------------------------------ parameters

def test_defaults_and_partial_overrides():
    cfg = parse_params(json.dumps({"finetune": {"weights": {"zero": 2}}}))
    assert cfg["finetune"]["weights"]["zero"] == 2.0
    assert cfg["finetune"]["weights"]["rec"] == DEFAULTS["finetune"]["weights"]["rec"]
    assert cfg["pretrain"]["weights"]["zero"] == 0.0  # the paper: λ_zero = 0 in pre-training
    assert parse_params(None)["model"] == DEFAULTS["model"]


@pytest.mark.parametrize("params, key", [
    ({"finetune": {"weights": {"zeroo": 1}}}, "clid.finetune.weights.zeroo"),
    ({"pretrain": {"steps": "many"}}, "clid.pretrain.steps"),
    ({"pretrain": {"crop": [4, 160]}}, "clid.pretrain.crop"),
    ({"finetune": {"heldout_fraction": 1.0}}, "clid.finetune.heldout_fraction"),
    ({"model": {"head": "rgb"}}, "clid.model.head"),
    ({"eval": {"transitions": [[0.0, 0.5]]}}, "clid.eval.transitions[0]"),
    ({"device": "tpu"}, "clid.device"),
    ({"finetune": {"weights": {"cons": -1}}}, "clid.finetune.weights.cons"),
    ({"relight": {"right": 1}}, "clid.relight.right"),
])
def test_bad_params_name_their_key(params, key):
    with pytest.raises(ConfigError) as err:
        parse_params(params)
    assert err.value.key == key


def test_params_must_be_json():
    with pytest.raises(ConfigError, match="not valid JSON"):
        parse_params("{steps: 3}")


# ------------------------------------------------------------------ split

@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 60), fraction=st.floats(0.01, 0.99), seed=st.integers(0, 2**31))
def test_split_is_a_deterministic_partition(n, fraction, seed):
    names = [f"s{i}" for i in range(n)]
    train, held = split_scenes(list(reversed(names)), fraction, seed)
    assert (train, held) == split_scenes(names, fraction, seed)  # order of input irrelevant
    assert set(train) | set(held) == set(names) and not set(train) & set(held)
    assert 1 <= len(held) <= n - 1
    assert len(held) == min(max(1, int(np.floor(fraction * n + 0.5))), n - 1)


def test_views_of_a_building_are_never_held_out():
    """Stills of one scenario building share its geometry (and the MIT pairs from it): they
    always train; procedural stills and stills the simulator did not name can be held out."""
    names = ([f"static{i:04d}_procedural" for i in range(10)]
             + [f"static{i:04d}_darklab" for i in range(10, 16)] + ["my_kitchen", "my_lab"])
    for seed in range(20):
        train, held = split_scenes(names, 0.3, seed)
        assert len(held) == 5 and not any(n.endswith("_darklab") for n in held)
        assert set(train) | set(held) == set(names)
    with pytest.raises(ValueError, match="none can be held out"):
        split_scenes([f"static{i:04d}_darklab" for i in range(4)], 0.25, 0)


def test_split_depends_on_seed():
    names = [f"s{i}" for i in range(30)]
    assert split_scenes(names, 0.2, 0)[1] != split_scenes(names, 0.2, 1)[1]


# ------------------------------------------------------------------ tables

def test_static_table_loads_with_levels_and_ground_truth(tmp_path):
    write_static_table(tmp_path / "s.parquet", 3, H, W, seed=0)
    scenes = load_static(tmp_path / "s.parquet")
    assert scenes.names == ["scene000", "scene001", "scene002"]
    np.testing.assert_allclose(scenes.levels[0], [0, 0.25, 0.5, 0.75, 1.0])
    assert scenes.images[0].shape == (5, H, W, 3)
    gt = scenes.ambient_gt["scene001"] + 0.5 * scenes.light_gt["scene001"]
    noisy = scenes.capture("scene001", 0.5)
    # captures are A + k·S plus noise and the demosaic's error at 24×32 (0.011–0.026 over
    # seeds 0–4; a capture of another level or scene is off by far more)
    assert np.abs(noisy - np.clip(gt, 0, 1)).mean() < 0.035
    assert np.abs(scenes.capture("scene001", 1.0) - np.clip(gt, 0, 1)).mean() > 0.035
    sub = scenes.subset(["scene002"])
    assert sub.names == ["scene002"] and list(sub.ambient_gt) == ["scene002"]


def _static_rows(path, rows, shape=(H, W, 3)):
    meta = {"height": shape[0], "width": shape[1]}
    with TensorTableWriter(path, "static", [ArraySpec("image", shape, "float32")],
                           {"scene": "string", "role": "string", "level": "float32"}, meta) as w:
        for scene, role, level, image in rows:
            w.append(scene=scene, role=role, level=level, image=image)


def test_static_table_without_ambient_capture_is_refused(tmp_path):
    img = np.full((H, W, 3), 0.2, np.float32)
    _static_rows(tmp_path / "s.parquet", [("a", "capture", 0.5, img), ("a", "capture", 1.0, img)])
    with pytest.raises(InputError, match="no capture at level 0"):
        load_static(tmp_path / "s.parquet")


def test_static_table_with_nan_or_wrong_channels_is_refused(tmp_path):
    img = np.full((H, W, 3), 0.2, np.float32)
    bad = img.copy()
    bad[3, 4, 1] = np.nan
    _static_rows(tmp_path / "nan.parquet", [("a", "capture", 0.0, img), ("a", "capture", 0.5, bad)])
    with pytest.raises(InputError, match="NaN"):
        load_static(tmp_path / "nan.parquet")
    _static_rows(tmp_path / "gray.parquet", [("a", "capture", 0.0, img[..., :1])], shape=(H, W, 1))
    with pytest.raises(InputError, match=r"expected \(H, W, 3\)"):
        load_static(tmp_path / "gray.parquet")
    write_mit_table(tmp_path / "mit.parquet", 1, H, W)
    with pytest.raises(InputError, match="expected 'static'"):
        load_static(tmp_path / "mit.parquet")


# ------------------------------------------------------------------ sampler

def test_mit_sampler_mixes_linearly_and_is_seeded(tmp_path):
    write_mit_table(tmp_path / "mit.parquet", 2, H, W, seed=1)
    scenes = load_mit_pairs(tmp_path / "mit.parquet")
    assert scenes.mixing and scenes.images[0].shape == (2, H, W, 3)
    a = BatchSampler(scenes, (16, 20), 3, seed=5, targets=4).sample()
    b = BatchSampler(scenes, (16, 20), 3, seed=5, targets=4).sample()
    np.testing.assert_array_equal(a.inputs, b.inputs)
    assert a.inputs.shape == (3, 2, 3, 16, 20) and a.targets.shape == (3, 4, 3, 16, 20)
    np.testing.assert_array_equal(a.target_levels[:, :2], [[0, 1]] * 3)
    # k = 0 target is the ambient image; the others lie on the line amb + k·(flash − amb).
    np.testing.assert_allclose(a.targets[:, 0], a.ambient)
    k = a.target_levels[:, 2].reshape(-1, 1, 1, 1)
    mixed = np.clip(a.targets[:, 0] + k * (a.targets[:, 1] - a.targets[:, 0]), 0, 1)
    unclipped = a.targets[:, 1] < 1.0
    np.testing.assert_allclose(a.targets[:, 2][unclipped], mixed[unclipped], atol=1e-5)


def test_static_sampler_uses_nonzero_inputs_and_all_levels(tmp_path):
    write_static_table(tmp_path / "s.parquet", 2, H, W)
    scenes = load_static(tmp_path / "s.parquet")
    batch = BatchSampler(scenes, (16, 16), 4, seed=0).sample()
    assert (batch.input_levels > 0).all()
    assert batch.targets.shape == (4, 5, 3, 16, 16)
    np.testing.assert_array_equal(batch.targets[:, 0], batch.ambient)
