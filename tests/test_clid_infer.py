"""Decomposing frame tables into decomposition tables (streamed, checked, atomic)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from fixtures.clid import write_sequence_tables

from lightning_pipe.clid.checkpoint import save_checkpoint
from lightning_pipe.clid.config import ModelConfig, parse_params
from lightning_pipe.clid.infer import decompose, relight_sequence
from lightning_pipe.clid.model import CLIDNet
from lightning_pipe.errors import InputError
from lightning_pipe.frames import FRAMES_KIND, SCALARS, FrameTable, frame_writer
from lightning_pipe.relight import DecompositionTable, relight
from lightning_pipe.store import ArraySpec, TensorTableWriter

H, W = 24, 32
# The architecture of the fixture's model: relight refuses a checkpoint of another one.
MODEL = {"depth": 2, "base_channels": 4, "light_channels": 1}


# The fixture's frames are 32 px wide: a block matcher that fits them (the default 64 px
# of disparity needs wider frames; test_too_narrow_frames_for_the_stereo_matcher_are_refused).
NARROW_MATCH = {"max_disparity": 16, "block": 3}


def params(**blocks):
    """The clid params for the fixture's model (relight refuses another architecture)."""
    relight = blocks.pop("relight", {})
    relight = {**relight, "stereo_consistent": {**NARROW_MATCH,
                                                **relight.get("stereo_consistent", {})}}
    return parse_params({"model": MODEL, "relight": relight, **blocks})


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("clid_infer")
    torch.manual_seed(0)
    model = CLIDNet(ModelConfig(**MODEL)).eval()
    with torch.no_grad():
        model.colour_raw.copy_(torch.tensor([0.3, 0.0, -0.2]))
    save_checkpoint(d / "model.pt", model, {})
    paths = write_sequence_tables(d / "seq", 7, H, W, seed=4, stereo=True)
    return d, model, paths


def test_every_frame_decomposed_with_metadata(setup, tmp_path):
    d, model, paths = setup
    # the model's split as it is (no Lee filter of the capture first)
    cfg = params(relight={"batch_size": 3}, denoise={"enabled": False})
    relight_sequence(d / "model.pt", paths["capture"], tmp_path / "relit.parquet", cfg)
    table = DecompositionTable(tmp_path / "relit.parquet")
    frames = FrameTable(paths["capture"])
    assert len(table) == 7 and table.stereo
    np.testing.assert_array_equal(table.timestamps_ns, frames.timestamps_ns)
    np.testing.assert_allclose(table.light_colour, model.light_colour.detach().numpy(), rtol=1e-6)
    meta = table.metadata
    assert meta["capture_level"] == 0.5 and len(meta["model_sha256"]) == 64
    assert meta["intrinsics"] == frames.intrinsics  # the frame table's metadata travels along
    # Stored components are what the model gives for each frame, whatever the batching.
    images = frames.images(list(range(7)))
    ambient, light = decompose(model, images, np.full(7, 0.5))
    got = [(a, s) for _, a, s in table.iter_components(batch_size=4)]
    stored_a = np.concatenate([g[0] for g in got])
    stored_s = np.concatenate([g[1] for g in got])
    np.testing.assert_allclose(stored_a, ambient, atol=2e-3, rtol=2e-3)  # float16 storage
    np.testing.assert_allclose(stored_s, light, atol=2e-3, rtol=2e-3)
    right = next(table.iter_components(batch_size=2, right=True))
    assert right[1].shape == (2, H, W, 3) and right[2].shape == (2, H, W, model.config.light_channels)
    relit = next(table.iter_relit([0.0, 1.0], batch_size=2))[1]
    np.testing.assert_allclose(relit[:, 0], np.clip(stored_a[:2], 0, 1), atol=1e-6)
    np.testing.assert_allclose(
        relit[:, 1], relight(stored_a[:2], stored_s[:2], table.light_colour, 1.0), atol=1e-6)


def test_too_narrow_frames_for_the_stereo_matcher_are_refused(setup, tmp_path):
    d, _, paths = setup
    out = tmp_path / "relit.parquet"
    wide = parse_params({"model": MODEL})          # the default matcher: 64 px of disparity
    assert wide["relight"]["stereo_consistent"]["enabled"]
    with pytest.raises(InputError, match="too narrow for clid.relight.stereo_consistent"):
        relight_sequence(d / "model.pt", paths["capture"], out, wide)
    assert not out.exists()


def test_right_camera_only_when_asked(setup, tmp_path):
    d, _, paths = setup
    relight_sequence(d / "model.pt", paths["capture"], tmp_path / "mono.parquet",
                     params(relight={"right": False}))
    assert not DecompositionTable(tmp_path / "mono.parquet").stereo


def test_stereo_consistent_split_keeps_the_right_capture_and_the_left_split(setup, tmp_path):
    d, model, paths = setup
    plain, consistent = tmp_path / "plain.parquet", tmp_path / "consistent.parquet"
    relight_sequence(d / "model.pt", paths["capture"], plain,
                     params(relight={"stereo_consistent": {"enabled": False}}))
    summary = relight_sequence(d / "model.pt", paths["capture"], consistent, params(
        relight={"stereo_consistent": {"enabled": True, "max_disparity": 16, "block": 3}}))
    a, b = DecompositionTable(plain), DecompositionTable(consistent)
    assert b.metadata["stereo_consistent"] == {"max_disparity": 16, "block": 3}
    assert a.metadata["stereo_consistent"] is None
    assert set(summary["stereo_consistent"]) == {"matched_fraction", "share_disagreement_median"}
    colour = a.light_colour
    for right in (False, True):
        (_, a_amb, a_light), = a.iter_components(batch_size=7, right=right)
        (_, b_amb, b_light), = b.iter_components(batch_size=7, right=right)
        if not right:   # the left split is the model's, untouched
            np.testing.assert_array_equal(a_amb, b_amb)
            np.testing.assert_array_equal(a_light, b_light)
        # the capture each split reconstructs is the same (float16 storage)
        np.testing.assert_allclose(b_amb + 0.5 * b_light * colour, a_amb + 0.5 * a_light * colour,
                                   atol=5e-3, rtol=5e-3)


def _frames(path, images):
    h, w = images[0].shape[:2]
    with frame_writer(path, h, w, {"capture_level": 0.5}) as writer:
        for i, img in enumerate(images):
            writer.append(frame_index=i, timestamp_ns=i, level=0.5, tx=0.0, ty=0.0, tz=0.0,
                          qx=0.0, qy=0.0, qz=0.0, qw=1.0, image=img)


def test_nan_frame_is_an_error_and_leaves_nothing(setup, tmp_path):
    d, _, _ = setup
    images = [np.full((H, W, 3), 0.3, np.float32) for _ in range(20)]
    images[17][5, 5, 0] = np.nan  # late in the sequence: after earlier batches were written
    _frames(tmp_path / "nan.parquet", images)
    out = tmp_path / "relit.parquet"
    with pytest.raises(InputError, match="frame 17: image holds NaN"):
        relight_sequence(d / "model.pt", tmp_path / "nan.parquet", out,
                         params(relight={"batch_size": 4}))
    assert not out.exists() and list(tmp_path.glob("*relit*")) == []


def test_wrong_channel_count_or_size_is_refused_before_writing(setup, tmp_path):
    d, _, _ = setup
    out = tmp_path / "relit.parquet"
    # A single-channel "image" column (e.g. an undemosaiced or grey recording).
    with TensorTableWriter(tmp_path / "gray.parquet", FRAMES_KIND, [ArraySpec("image", (H, W, 1))],
                           SCALARS, {"height": H, "width": W}) as w:
        w.append(frame_index=0, timestamp_ns=0, level=0.5, tx=0.0, ty=0.0, tz=0.0, qx=0.0,
                 qy=0.0, qz=0.0, qw=1.0, image=np.zeros((H, W, 1)))
    with pytest.raises(InputError, match=r"shape \(24, 32, 1\); frames are linear RGB"):
        relight_sequence(d / "model.pt", tmp_path / "gray.parquet", out, params())
    # Images whose size disagrees with the table's metadata.
    with TensorTableWriter(tmp_path / "size.parquet", FRAMES_KIND, [ArraySpec("image", (H, W, 3))],
                           SCALARS, {"height": H + 2, "width": W}) as w:
        w.append(frame_index=0, timestamp_ns=0, level=0.5, tx=0.0, ty=0.0, tz=0.0, qx=0.0,
                 qy=0.0, qz=0.0, qw=1.0, image=np.zeros((H, W, 3)))
    with pytest.raises(InputError, match=r"shape \(24, 32, 3\); .* size, \(26, 32, 3\)"):
        relight_sequence(d / "model.pt", tmp_path / "size.parquet", out, params())
    assert not out.exists()


def test_bad_model_file_is_refused(setup, tmp_path):
    _, _, paths = setup
    (tmp_path / "m.pt").write_text("garbage")
    with pytest.raises(InputError, match="not a readable torch checkpoint"):
        relight_sequence(tmp_path / "m.pt", paths["capture"], tmp_path / "o.parquet", params())
    assert not (tmp_path / "o.parquet").exists()


def test_larger_frames_run_at_the_training_pixel_density(setup, tmp_path):
    d, model, _ = setup
    save_checkpoint(tmp_path / "m.pt", model, {"image_size": [H, W]})
    paths = write_sequence_tables(tmp_path / "big", 3, 2 * H, 2 * W, seed=5, references=())
    relight_sequence(tmp_path / "m.pt", paths["capture"], tmp_path / "relit.parquet", params())
    table = DecompositionTable(tmp_path / "relit.parquet")
    assert table.metadata["clid_input_scale"] == 2 * model.config.scale
    assert next(table.iter_components())[1].shape == (3, 2 * H, 2 * W, 3)


def test_rgb_light_variant_writes_three_channel_light(tmp_path):
    torch.manual_seed(0)
    rgb = {"depth": 1, "base_channels": 3, "light_channels": 3}
    model = CLIDNet(ModelConfig(**rgb)).eval()
    save_checkpoint(tmp_path / "m.pt", model, {})
    paths = write_sequence_tables(tmp_path / "seq", 2, H, W, seed=6, references=())
    relight_sequence(tmp_path / "m.pt", paths["capture"], tmp_path / "relit.parquet",
                     parse_params({"model": rgb, "denoise": {"enabled": False}}))
    table = DecompositionTable(tmp_path / "relit.parquet")
    _, ambient, light = next(table.iter_components())
    assert light.shape == (2, H, W, 3)
    # Relit to the capture level, the RGB variant gives back the (unsaturated) capture.
    frames = FrameTable(paths["capture"]).images([0, 1])
    relit = relight(ambient, light, table.light_colour, 0.5)
    unsaturated = frames < 0.99
    np.testing.assert_allclose(relit[unsaturated], frames[unsaturated], atol=3e-3)


def test_checkpoint_of_another_architecture_is_refused(setup, tmp_path):
    """relight checks the checkpoint against the params' model (issue 13)."""
    d, _, paths = setup
    out = tmp_path / "relit.parquet"
    with pytest.raises(InputError, match="depth"):
        relight_sequence(d / "model.pt", paths["capture"], out,
                         parse_params({"model": {**MODEL, "depth": 3}}))
def test_checkpoint_of_another_config_is_refused_by_relight(setup, tmp_path):
    d, _, paths = setup
    out = tmp_path / "o.parquet"
    for other in ({}, {"model": {**MODEL, "head": "direct"}}, {"model": {**MODEL, "norm": "none"}},
                  {"model": {**MODEL, "light_channels": 3}}):
        with pytest.raises(InputError, match="another architecture"):
            relight_sequence(d / "model.pt", paths["capture"], out, parse_params(other))
        assert not out.exists()


@pytest.mark.parametrize("size", [(H // 2, W // 2), (H, 2 * W), (3 * H // 2, 3 * W // 2)])
def test_frames_of_another_pixel_density_are_refused(setup, tmp_path, size):
    _, model, _ = setup
    save_checkpoint(tmp_path / "m.pt", model, {"image_size": [H, W]})
    paths = write_sequence_tables(tmp_path / "f", 2, *size, seed=7, references=())
    out = tmp_path / "o.parquet"
    with pytest.raises(InputError, match="trained on"):
        relight_sequence(tmp_path / "m.pt", paths["capture"], out, params())
    assert not out.exists()
