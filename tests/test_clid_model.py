"""CLID network, relighting twin and checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.clid.checkpoint import (
    FORMAT,
    load_encoder,
    load_model,
    read_checkpoint,
    save_checkpoint,
)
from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.clid.model import CLIDNet, relight_torch
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.relight import relight

TINY = ModelConfig(depth=2, base_channels=4)


def _net(config: ModelConfig = TINY, seed: int = 0) -> CLIDNet:
    torch.manual_seed(seed)
    return CLIDNet(config).eval()


@settings(max_examples=12, deadline=None)
@given(h=st.integers(5, 37), w=st.integers(5, 37), depth=st.integers(1, 3),
       head=st.sampled_from(["ambient_ratio", "ratio", "direct"]), scale=st.sampled_from([1, 2, 4]),
       context=st.booleans(), channels=st.sampled_from([1, 3]))
def test_any_size_gives_nonnegative_maps_of_input_size(h, w, depth, head, scale, context,
                                                       channels):
    net = _net(ModelConfig(depth=depth, base_channels=3, head=head, scale=scale,
                           global_context=context, light_channels=channels))
    x = torch.rand(2, 3, h, w)
    with torch.no_grad():
        a, s = net(x, torch.tensor([0.5, 1.0]))
    assert a.shape == (2, 3, h, w) and s.shape == (2, channels, h, w)
    assert (a >= 0).all() and (s >= 0).all()
    if head != "direct":  # the onboard light only adds light: A never exceeds the capture
        assert (a <= x + 1e-6).all()


@pytest.mark.parametrize("head", ["ambient_ratio", "ratio"])
@pytest.mark.parametrize("channels", [1, 3])
def test_ratio_head_reproduces_the_capture_at_its_own_level(channels, head):
    """Whatever the weights: relit to the input level, an unsaturated capture comes back
    (exactly with an RGB light map, in luminance with the paper's one-channel S_F)."""
    net = _net(ModelConfig(depth=2, base_channels=4, light_channels=channels, head=head), seed=1)
    x = torch.rand(2, 3, 16, 16) * 0.9
    k = torch.tensor([0.5, 0.75])
    with torch.no_grad():
        a, s = net(x, k)
        again = relight_torch(a, s, net.light_colour, k)
    assert s.shape[1] == channels
    lum = torch.tensor([0.2126, 0.7152, 0.0722]).view(1, 3, 1, 1)
    assert torch.allclose((again * lum).sum(1), (x * lum).sum(1), atol=1e-5)
    if channels == 3:
        assert torch.allclose(again, x, atol=1e-5)


def test_ambient_ratio_head_share_follows_the_level():
    """Same image content, any weights: at k = 0 the capture is all ambient; the
    ambient share rho / (rho + k) falls as the level rises."""
    net = _net(ModelConfig(depth=2, base_channels=4, head="ambient_ratio"), seed=2)
    x = torch.rand(1, 3, 16, 16) * 0.8
    with torch.no_grad():
        a0, _ = net(x, torch.tensor([0.0]))
    assert torch.allclose(a0, x)
    # rho does not depend on k when the k plane is ignored: zero its input weights.
    with torch.no_grad():
        net.encoder.stem[0].weight[:, 3] = 0.0
        shares = [float((net(x, torch.tensor([k]))[0] / x).mean()) for k in (0.25, 0.5, 1.0)]
    assert shares[0] > shares[1] > shares[2] > 0.0


@pytest.mark.parametrize("head", ["ambient_ratio", "ratio"])
def test_ratio_head_lets_saturated_pixels_be_brighter(head):
    net = _net(ModelConfig(depth=2, base_channels=4, head=head))
    x = torch.full((1, 3, 8, 8), 0.3)
    x[..., 2:4, 2:4] = 1.0
    with torch.no_grad():
        a, s = net(x, torch.tensor([0.5]))
        relit = relight_torch(a, s, net.light_colour, torch.tensor([0.5]))
    assert (relit[..., 2:4, 2:4] > 1.0).all() and torch.allclose(relit[..., 5:, 5:].sum(1), x[..., 5:, 5:].sum(1), atol=0.05)


def test_light_colour_positive_with_mean_one():
    net = _net()
    with torch.no_grad():
        net.colour_raw.copy_(torch.tensor([-4.0, 0.0, 3.0]))
    c = net.light_colour
    assert (c > 0).all() and abs(float(c.detach().mean()) - 1.0) < 1e-6


def test_torch_relight_matches_shared_numpy_operator():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 0.5, (2, 5, 6, 3)).astype(np.float32)
    s = rng.uniform(0, 0.8, (2, 5, 6, 1)).astype(np.float32)
    c = np.array([1.1, 1.0, 0.9], dtype=np.float32)
    k = np.array([0.0, 0.3, 1.0], dtype=np.float32)
    expected = relight(a, s, c, k, clip=False)  # (2, K, H, W, 3)
    got = relight_torch(torch.from_numpy(a).permute(0, 3, 1, 2), torch.from_numpy(s).permute(0, 3, 1, 2),
                        torch.from_numpy(c), torch.from_numpy(np.tile(k, (2, 1))))
    np.testing.assert_allclose(got.permute(0, 1, 3, 4, 2).numpy(), expected, rtol=1e-6)


def test_checkpoint_round_trip_and_encoder(tmp_path):
    net = _net(seed=3)
    path = tmp_path / "m.pt"
    save_checkpoint(path, net, {"stage": "pretrain"})
    raw = torch.load(path, weights_only=True)  # must load without unpickling code
    assert raw["format"] == FORMAT and len(raw["light_colour"]) == 3
    loaded, meta = load_model(path)
    assert meta["stage"] == "pretrain" and meta["model_config"] == TINY
    x = torch.rand(2, 3, 13, 19)
    k = torch.tensor([0.5, 0.25])
    with torch.no_grad():
        for got, want in zip(loaded(x, k), net(x, k), strict=True):
            assert torch.equal(got, want)
        encoder = load_encoder(path)
        features = encoder.encode(x, k)
        assert torch.equal(features, net.encode(x, k))
    f = encoder.downsample_factor
    assert f == 2 * 2**2  # default scale 2, depth 2
    assert features.shape == (2, encoder.out_channels, -(-13 // f), -(-19 // f))


def test_checkpoint_of_other_architecture_is_a_clear_error(tmp_path):
    path = tmp_path / "m.pt"
    save_checkpoint(path, _net(), {})
    with pytest.raises(InputError, match="another architecture: depth=2"):
        load_model(path, expected=ModelConfig(depth=3, base_channels=4))
    # A checkpoint whose config does not describe its weights (e.g. edited or mixed up).
    raw = torch.load(path, weights_only=True)
    raw["config"]["base_channels"] = 8
    torch.save(raw, tmp_path / "mixed.pt")
    with pytest.raises(InputError, match="weights do not fit the model config"):
        load_model(tmp_path / "mixed.pt")
    del raw["config"]["light_channels"]
    torch.save(raw, tmp_path / "old.pt")
    with pytest.raises(InputError, match="older CLID version"):
        load_model(tmp_path / "old.pt")
    raw["config"]["light_channels"] = 1
    raw["config"]["depth"] = 99
    torch.save(raw, tmp_path / "bad_config.pt")
    with pytest.raises(InputError, match="unusable model config"):
        load_model(tmp_path / "bad_config.pt")


def test_unusable_checkpoint_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_checkpoint(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="not a readable torch checkpoint"):
        read_checkpoint(tmp_path / "junk.pt")
    torch.save({"format": "someone.else/1", "state_dict": {}}, tmp_path / "other.pt")
    with pytest.raises(InputError, match="format"):
        read_checkpoint(tmp_path / "other.pt")
    save_checkpoint(tmp_path / "ok.pt", _net(), {})
    data = (tmp_path / "ok.pt").read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="not a readable"):
        read_checkpoint(tmp_path / "cut.pt")
    raw = torch.load(tmp_path / "ok.pt", weights_only=True)
    raw["state_dict"]["head.bias"] = torch.full((4,), float("nan"))
    torch.save(raw, tmp_path / "nan.pt")
    with pytest.raises(InputError, match="NaN"):
        load_model(tmp_path / "nan.pt")


def test_model_config_is_checked():
    with pytest.raises(ConfigError, match="clid.model.head"):
        ModelConfig(head="rgb")
    with pytest.raises(ConfigError, match="clid.model.depth"):
        ModelConfig(depth=0)


def test_saturation_weight_ramps_in_from_the_clipped_border():
    from lightning_pipe.clid.model import saturation_weight

    x = torch.full((1, 3, 20, 20), 0.4)
    x[..., 4:16, 4:16] = 1.0
    hard, ramped = saturation_weight(x, 0), saturation_weight(x, 2)
    assert torch.equal(hard, (x.amax(1, keepdim=True) >= 0.999).to(x.dtype))
    assert float(ramped[..., 10, 10]) == 1.0                  # deep inside: all the extra light
    assert 0.0 < float(ramped[..., 4, 10]) < float(ramped[..., 6, 10]) <= 1.0  # rises inward
    assert float(ramped[..., 2, 10]) == 0.0 and (ramped <= hard).all()  # only clipped pixels


def test_saturation_ramp_is_checked():
    with pytest.raises(ConfigError, match="clid.model.saturation_ramp"):
        ModelConfig(saturation_ramp=-1)
