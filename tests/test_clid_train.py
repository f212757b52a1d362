"""CLID losses and the two training stages (tiny models, a few steps)."""

from __future__ import annotations

import csv

import pytest
import torch
from fixtures.clid import write_mit_table, write_static_table

from lightning_pipe.clid.checkpoint import load_model
from lightning_pipe.clid.config import model_config, parse_params
from lightning_pipe.clid.data import BatchSampler, load_mit_pairs
from lightning_pipe.clid.losses import clid_losses, image_distance, log_distance
from lightning_pipe.clid.model import CLIDNet
from lightning_pipe.clid.train import LOG_COLUMNS, train_stage
from lightning_pipe.errors import InputError

H, W = 24, 32
TINY = {"model": {"depth": 2, "base_channels": 4},
        "pretrain": {"steps": 12, "batch_size": 2, "crop": [16, 16]},
        "finetune": {"steps": 12, "batch_size": 2, "crop": [16, 16], "heldout_fraction": 0.34}}


def test_clip_aware_distance():
    target = torch.tensor([1.0, 0.5])
    # Over-shooting a saturated pixel costs nothing: the sensor would have clipped it too.
    assert float(image_distance(torch.tensor([1.7, 0.5]), target, 1.0, 1.0)) == 0.0
    # Over-shooting an unsaturated pixel costs, with a gradient that pulls it back.
    pred = torch.tensor([1.0, 1.3], requires_grad=True)
    loss = image_distance(pred, target, 1.0, 0.0)
    loss.backward()
    assert float(loss.detach()) > 0 and pred.grad[1] > 0 and pred.grad[0] == 0


class _Oracle(torch.nn.Module):
    """Returns the true decomposition whatever the input: every loss must vanish."""

    def __init__(self, ambient, light, colour):
        super().__init__()
        self.ambient, self.light = ambient, light
        self.light_colour = colour

    def forward(self, x, k):
        n = x.shape[0] // self.ambient.shape[0]
        return (self.ambient.repeat_interleave(n, 0), self.light.repeat_interleave(n, 0))


def test_losses_vanish_for_the_true_decomposition_and_not_otherwise():
    g = torch.Generator().manual_seed(0)
    a = torch.rand(2, 3, 8, 8, generator=g) * 0.3
    s = torch.rand(2, 1, 8, 8, generator=g) * 0.6
    c = torch.tensor([1.1, 1.0, 0.9])
    levels = torch.tensor([0.0, 0.25, 0.5, 1.0]).repeat(2, 1)
    images = (a[:, None] + levels[:, :, None, None, None] * (s * c.view(1, 3, 1, 1))[:, None]).clamp(0, 1)
    weights = {"rec": 1.0, "amb": 1.0, "amb_log": 1.0, "aux": 1.0, "zero": 0.0, "cons": 1.0}
    loss_cfg = {"linear": 1.0, "gamma": 1.0}
    terms = clid_losses(_Oracle(a, s, c), images[:, 2:], levels[:, 2:], images, levels,
                        images[:, 0], weights, loss_cfg)
    assert float(terms["total"]) < 1e-6
    wrong = clid_losses(_Oracle(a * 1.5, s, c), images[:, 2:], levels[:, 2:], images, levels,
                        images[:, 0], weights, loss_cfg)
    assert float(wrong["amb"]) > 0.01 and float(wrong["rec"]) > 0.01
    assert float(wrong["amb_log"]) > 0.1


def test_log_distance_weighs_a_factor_the_same_in_dark_and_bright_scenes():
    """Halving the ambient costs the same in a dim and a bright scene (L1 would not), and
    saturated targets carry no information about how bright the ambient really was."""
    dim, bright = torch.full((1, 3, 8, 8), 0.05), torch.full((1, 3, 8, 8), 0.5)
    cost_dim, cost_bright = log_distance(dim / 2, dim), log_distance(bright / 2, bright)
    assert float(log_distance(dim, dim)) == 0.0
    assert abs(float(cost_dim) - float(cost_bright)) < 0.05 * float(cost_bright)
    assert float(image_distance(dim / 2, dim, 1.0, 0.0)) < 0.2 * float(image_distance(bright / 2, bright, 1.0, 0.0))
    target = bright.clone()
    target[..., :4] = 1.0
    pred = bright.clone()
    pred[..., :4] = 0.1
    assert float(log_distance(pred, target)) == 0.0


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    d = tmp_path_factory.mktemp("clid_train")
    write_mit_table(d / "mit.parquet", 3, H, W, seed=1)
    write_static_table(d / "static.parquet", 3, H, W, seed=2)
    return d


def test_pretrain_then_finetune_writes_checkpoints_logs_and_split(tables, tmp_path):
    cfg = parse_params(TINY)
    pre = train_stage("pretrain", tables / "mit.parquet", tmp_path / "pre.pt",
                      tmp_path / "pre.csv", cfg)
    assert "split" not in pre
    ft = train_stage("finetune", tables / "static.parquet", tmp_path / "model.pt",
                     tmp_path / "ft.csv", cfg, init=tmp_path / "pre.pt")
    _, meta = load_model(tmp_path / "model.pt")
    split = meta["split"]
    assert split == ft["split"]
    assert len(split["heldout"]) == 1 and set(split["train"]) | set(split["heldout"]) == {
        "scene000", "scene001", "scene002"}
    assert [s["stage"] for s in meta["lineage"]] == ["pretrain", "finetune"]
    assert meta["lineage"][1]["init"]["sha256"]
    with open(tmp_path / "ft.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12 and tuple(rows[0]) == LOG_COLUMNS
    # λ_zero > 0 in fine-tuning; the default head returns the k = 0 capture as A by
    # construction, so L_zero is exactly 0 there (test_ratio_head_* cover the others).
    assert float(rows[0]["zero"]) == 0 and float(rows[0]["amb_log"]) > 0
    with open(tmp_path / "pre.csv") as f:
        assert all(float(r["zero"]) == 0 for r in csv.DictReader(f))


def test_training_is_deterministic_and_learns(tables, tmp_path):
    cfg = parse_params({**TINY, "pretrain": {**TINY["pretrain"], "steps": 100, "batch_size": 4,
                                             "lr": 3e-3}})
    for name in ("a", "b"):
        train_stage("pretrain", tables / "mit.parquet", tmp_path / f"{name}.pt",
                    tmp_path / f"{name}.csv", cfg)
    ma, _ = load_model(tmp_path / "a.pt")
    mb, _ = load_model(tmp_path / "b.pt")
    for (ka, va), (_, vb) in zip(ma.state_dict().items(), mb.state_dict().items(), strict=True):
        assert torch.equal(va, vb), ka
    # Learns: on fixed batches it never trained on, the trained model beats its own init.
    torch.manual_seed(cfg["seed"])
    init = CLIDNet(model_config(cfg)).eval()
    st_cfg = cfg["pretrain"]
    sampler = BatchSampler(load_mit_pairs(tables / "mit.parquet"), st_cfg["crop"], 8, seed=99,
                           sensor_noise=True)
    totals = {"init": 0.0, "trained": 0.0}
    with torch.no_grad():
        for _ in range(4):
            b = sampler.sample()
            t = [torch.from_numpy(getattr(b, n)) for n in
                 ("inputs", "input_levels", "targets", "target_levels", "ambient")]
            for name, model in (("init", init), ("trained", ma.eval())):
                totals[name] += float(clid_losses(model, *t, st_cfg["weights"], cfg["loss"])["total"])
    assert totals["trained"] < 0.8 * totals["init"]


def test_init_from_another_architecture_fails_before_training(tables, tmp_path):
    cfg = parse_params(TINY)
    train_stage("pretrain", tables / "mit.parquet", tmp_path / "pre.pt", tmp_path / "pre.csv", cfg)
    bigger = parse_params({**TINY, "model": {"depth": 2, "base_channels": 6}})
    with pytest.raises(InputError, match="another architecture: base_channels=4"):
        train_stage("finetune", tables / "static.parquet", tmp_path / "ft.pt",
                    tmp_path / "ft.csv", bigger, init=tmp_path / "pre.pt")
    assert not (tmp_path / "ft.pt").exists() and not (tmp_path / "ft.csv").exists()


def test_wrong_table_kind_is_refused(tables, tmp_path):
    with pytest.raises(InputError, match="expected 'mit_pairs'"):
        train_stage("pretrain", tables / "static.parquet", tmp_path / "x.pt", tmp_path / "x.csv",
                    parse_params(TINY))
    assert not (tmp_path / "x.pt").exists()


def test_learning_curve_logs_heldout_metrics(tables, tmp_path):
    cfg = parse_params({**TINY, "finetune": {**TINY["finetune"], "curve_every": 3}})
    train_stage("finetune", tables / "static.parquet", tmp_path / "m.pt", tmp_path / "ft.csv", cfg)
    with open(tmp_path / "ft.csv") as f:
        rows = list(csv.DictReader(f))
    probed = [r for r in rows if r["heldout_psnr"]]
    assert [int(r["step"]) for r in probed] == [2, 5, 8, 11][:len(probed)] and len(probed) >= 2
    assert all(0 < float(r["heldout_ssim"]) <= 1 and float(r["heldout_psnr"]) > 0 for r in probed)
