"""ILC network, training and checkpoints: it learns the synthetic oracle, is seeded, and
refuses checkpoints of another config."""

import csv

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from test_policy_common import (
    TINY_CLID,
    tiny_clid_checkpoint,
    tiny_params,
    write_oracle_with_scores,
    write_sequence,
)

from lightning_pipe.clid.checkpoint import load_encoder
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.policy.checkpoint import load_policy
from lightning_pipe.policy.data import oracle_energy, write_tuples
from lightning_pipe.policy.model import IlluminationPolicy, pooled_width
from lightning_pipe.policy.train import (
    class_weights,
    regret_temperature,
    soft_targets,
    split_rows,
    train_policy,
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("policy")
    params = tiny_params(epochs=40, validation_fraction=0.25)
    clid = tiny_clid_checkpoint(root / "clid.pt")
    sources = [write_sequence(root, "a", 40, seed=0), write_sequence(root, "b", 40, seed=1, phase=2.0)]
    write_tuples(root / "tuples.parquet", sources, params)
    summary = train_policy(root / "tuples.parquet", clid, params, root / "policy.pt", root / "log.csv")
    return root, params, summary


def test_training_learns_the_oracle_and_logs_every_epoch(trained):
    root, params, summary = trained
    rows = list(csv.DictReader((root / "log.csv").read_text().splitlines()))
    assert [int(r["epoch"]) for r in rows] == list(range(1, params.epochs + 1))
    assert float(rows[-1]["train_loss"]) < 0.8 * float(rows[0]["train_loss"])
    # 5 classes: chance is 0.2; a frozen random-init tiny encoder still resolves brightness.
    assert summary["final"]["train_accuracy"] > 0.5
    assert summary["val_tuples"] > 0 and summary["kept_by"] == "lowest validation loss"
    assert summary["trainable_parameters"] < summary["parameters"]  # encoder frozen


def test_frozen_encoder_keeps_the_clid_weights(trained):
    root, _, _ = trained
    model, meta = load_policy(root / "policy.pt")
    clid = load_encoder(root / "clid.pt")
    for name, tensor in clid.state_dict().items():
        torch.testing.assert_close(model.encoder.state_dict()[name], tensor)
    assert meta["clid_checkpoint"]["sha256"]


def test_training_is_deterministic(tmp_path, trained):
    root, params, _ = trained
    train_policy(root / "tuples.parquet", root / "clid.pt", params, tmp_path / "again.pt",
                 tmp_path / "log.csv")
    a, _ = load_policy(root / "policy.pt")
    b, _ = load_policy(tmp_path / "again.pt")
    for (name, x), y in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        torch.testing.assert_close(x, y, msg=name)


def test_checkpoint_of_another_config_is_refused(trained):
    root, _, _ = trained
    with pytest.raises(InputError, match="levels"):
        load_policy(root / "policy.pt", tiny_params(levels=[0.0, 0.5, 1.0]))
    with pytest.raises(InputError, match="input size"):
        load_policy(root / "policy.pt", tiny_params(input_width=24))


def test_damaged_checkpoints_are_refused(tmp_path, trained):
    root, _, _ = trained
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(InputError, match="not a readable"):
        load_policy(tmp_path / "junk.pt")
    with pytest.raises(InputError, match="format"):
        load_policy(root / "clid.pt")  # a CLID checkpoint is not a policy
    payload = torch.load(root / "policy.pt", weights_only=True)
    payload["state_dict"]["head.mlp.0.weight"] = torch.zeros(3, 3)
    torch.save(payload, tmp_path / "wrong.pt")
    with pytest.raises(InputError, match="wrong shape"):
        load_policy(tmp_path / "wrong.pt")
    payload = torch.load(root / "policy.pt", weights_only=True)
    payload["state_dict"]["head.mlp.0.bias"][0] = float("nan")
    torch.save(payload, tmp_path / "nan.pt")
    with pytest.raises(InputError, match="NaN"):
        load_policy(tmp_path / "nan.pt")


def test_network_shapes_and_previous_level_matters():
    from lightning_pipe.clid.model import CLIDEncoder

    torch.manual_seed(0)
    model = IlluminationPolicy(CLIDEncoder(TINY_CLID), 7, [8], 0.0).eval()
    image = torch.rand(3, 3, 13, 17)  # sizes that are not multiples of 2**depth
    prev = torch.tensor([[0.0], [0.5], [1.0]])
    assert model.features(image, prev).shape == (3, pooled_width(model.encoder))
    logits = model(image, prev)
    assert logits.shape == (3, 7) and torch.isfinite(logits).all()
    same = model(image[:1].expand(2, -1, -1, -1), torch.tensor([[0.0], [1.0]]))
    assert not torch.allclose(same[0], same[1])


def test_class_weights_balance_the_classes():
    targets = np.array([0] * 90 + [1] * 9 + [3] * 1)
    w = class_weights(targets, 5, "inverse_frequency")
    counts = np.bincount(targets, minlength=5)
    assert w[2] == 0 and w[4] == 0
    assert np.isclose((w * counts).sum(), len(targets))  # mean weight per sample is 1
    assert w[0] < w[1] <= w[3] <= 10 * w[0] + 1e-6  # clipped at 10x the smallest
    np.testing.assert_allclose(class_weights(targets, 5, "none")[[0, 1, 3]], 1.0)


def test_validation_split_is_by_time():
    sc = {"sequence": np.array(["a"] * 10 + ["b"] * 4), "frame_index": np.r_[np.arange(10), np.arange(4)]}
    train, val = split_rows(sc, {"a": 10, "b": 4}, 0.25)
    assert set(val) == {7, 8, 9, 13} and len(train) + len(val) == 14


def test_command_line_tuples_and_train(tmp_path):
    import json

    from lightning_pipe.cli import main

    params = json.dumps(tiny_params(epochs=3).to_json())
    clid = tiny_clid_checkpoint(tmp_path / "clid.pt")
    a = write_sequence(tmp_path, "a", 12)
    tuples = tmp_path / "tuples.parquet"
    assert main(["policy-tuples", "--sequence", "a", str(a.decomposition), str(a.schedule),
                 "--out", str(tuples), "--params", params]) == 0
    out = tmp_path / "policy" / "model.pt"
    assert main(["policy-train", "--tuples", str(tuples), "--clid", str(clid), "--out",
                 str(out), "--log-csv", str(tmp_path / "policy" / "log.csv"), "--summary",
                 str(tmp_path / "policy" / "summary.json"), "--params", params]) == 0
    summary = json.loads((tmp_path / "policy" / "summary.json").read_text())
    assert summary["checkpoint_bytes"] == out.stat().st_size and summary["parameters"] > 0
    # A bad key is named before anything is read or written.
    assert main(["policy-train", "--tuples", str(tuples), "--clid", str(clid), "--out",
                 str(tmp_path / "x.pt"), "--log-csv", str(tmp_path / "x.csv"),
                 "--params", '{"epochs": -1}']) == 2
    assert not (tmp_path / "x.pt").exists()
    # A CLID checkpoint that is not one is refused by name.
    (tmp_path / "bad.pt").write_bytes(b"\0" * 10)
    assert main(["policy-train", "--tuples", str(tuples), "--clid", str(tmp_path / "bad.pt"),
                 "--out", str(tmp_path / "x.pt"), "--log-csv", str(tmp_path / "x.csv"),
                 "--params", params]) == 2


def test_multiplicity_weight_equals_repeating_the_row():
    from lightning_pipe.policy.train import WeightedCrossEntropy

    torch.manual_seed(0)
    logits, target = torch.randn(4, 5), torch.tensor([0, 1, 1, 3])
    loss = WeightedCrossEntropy(torch.tensor([1.0, 2.0, 0.5, 1.0, 3.0]), 0.1)
    repeated = loss(logits[[0, 1, 1, 1, 2, 3, 3]], target[[0, 1, 1, 1, 2, 3, 3]], torch.ones(7))
    weighted = loss(logits, target, torch.tensor([1.0, 3.0, 1.0, 2.0]))
    torch.testing.assert_close(repeated, weighted)


def test_finetuning_moves_the_encoder(tmp_path, trained):
    root, _, _ = trained
    params = tiny_params(epochs=2, finetune_encoder=True, validation_fraction=0.25)
    summary = train_policy(root / "tuples.parquet", root / "clid.pt", params,
                           tmp_path / "ft.pt", tmp_path / "log.csv")
    assert summary["trainable_parameters"] == summary["parameters"]
    model, _ = load_policy(tmp_path / "ft.pt")
    clid = load_encoder(root / "clid.pt")
    moved = [not torch.allclose(model.encoder.state_dict()[k], v) for k, v in clid.state_dict().items()]
    assert any(moved)
    rows = list(csv.DictReader((tmp_path / "log.csv").read_text().splitlines()))
    assert len(rows) == 2 and all(np.isfinite(float(r["val_loss"])) for r in rows)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (12, 5), elements=st.floats(0, 5).map(lambda x: round(x, 3))),
       st.floats(0.3, 0.8))
def test_regret_temperature_gives_the_asked_top_mass(raw, mass):
    regret = raw - raw.min(axis=1, keepdims=True)
    weight = np.arange(1, 13, dtype=np.float64)
    # As τ → 0 a row's top mass is 1 / (its number of best levels); as τ → ∞ it is 1/5.
    top_cold = np.average(1.0 / (regret == 0).sum(axis=1), weights=weight)
    try:
        tau = regret_temperature(regret, weight, mass)
    except InputError:  # only a mass outside what these regrets reach is refused
        assert np.all(regret == 0) or mass >= top_cold - 1e-3
        return
    q = soft_targets(regret, tau)
    np.testing.assert_allclose(q.sum(axis=1), 1.0, rtol=1e-5)
    assert np.average(q.max(axis=1), weights=weight) == pytest.approx(mass, abs=1e-4)
    best = regret.argmin(axis=1)
    assert np.all(q[np.arange(12), best] >= q.max(axis=1) - 1e-6)  # the best level leads


def test_soft_target_loss_weights_levels_by_regret():
    """Cross-entropy on the regret target charges a 0 where the best level was 2 more than
    a 1 there (the oracle_level loss charges both the same)."""
    from lightning_pipe.policy.train import WeightedCrossEntropy

    regret = np.array([[2.0, 0.3, 0.0, 0.3, 1.0]])
    soft = torch.from_numpy(soft_targets(regret, 0.5))
    loss = WeightedCrossEntropy(torch.ones(5))
    target, weight = torch.tensor([2]), torch.ones(1)
    sure_of = {k: torch.full((1, 5), -5.0).index_fill_(1, torch.tensor([k]), 5.0)
               for k in range(5)}
    soft_loss = {k: float(loss(v, target, weight, soft)) for k, v in sure_of.items()}
    hard_loss = {k: float(loss(v, target, weight)) for k, v in sure_of.items()}
    assert soft_loss[2] < soft_loss[1] < soft_loss[0]
    assert hard_loss[0] == pytest.approx(hard_loss[1])


def test_training_on_held_regret_targets(tmp_path):
    root = tmp_path
    sources = [write_sequence(root, "a", 30, seed=0), write_sequence(root, "b", 30, seed=1,
                                                                     phase=2.0)]
    params = tiny_params(epochs=30, targets="held_regret", validation_fraction=0.25)
    energies = {}
    for src in sources:
        scores, _ = write_oracle_with_scores(src)
        energies[src.name] = oracle_energy(src.schedule, scores, src.decomposition, params.levels)
    clid = tiny_clid_checkpoint(root / "clid.pt")
    write_tuples(root / "plain.parquet", sources, params)
    with pytest.raises(InputError, match="no regret"):
        train_policy(root / "plain.parquet", clid, params, root / "x.pt", root / "x.csv")
    assert not (root / "x.pt").exists()
    write_tuples(root / "tuples.parquet", sources, params, energies=energies)
    with pytest.raises(InputError, match="regrets were made for"):  # another control rate
        train_policy(root / "tuples.parquet", clid, tiny_params(epochs=1, targets="held_regret",
                                                                decision_interval=4),
                     root / "x.pt", root / "x.csv")
    summary = train_policy(root / "tuples.parquet", clid, params, root / "p.pt", root / "log.csv")
    assert summary["targets"] == "held_regret" and summary["regret_temperature"] > 0
    # What the loss optimises: the regret of the policy's choices, far below a random level's.
    regret = summary["train_decision_regret"]
    assert regret["best"] == 0 and regret["policy"] < 0.5 * regret["uniform"]
    _check_kept_epoch_minimises_the_trained_loss(root, params, summary)
    plain = train_policy(root / "tuples.parquet", clid, tiny_params(epochs=30), root / "q.pt",
                         root / "q.csv")
    assert plain["targets"] == "oracle_level" and plain["regret_temperature"] is None
    # The oracle's level at t is not the best held decision from every previous level, so
    # cloning it leaves more regret than training on the regret itself.
    assert regret["policy"] < 0.5 * plain["train_decision_regret"]["policy"]


def _check_kept_epoch_minimises_the_trained_loss(root, params, summary):
    """The kept checkpoint is the epoch of least validation loss, and that loss is the soft
    target's cross-entropy (what held_regret trains), recomputed here from the saved model;
    val_regret is the regret of its own choices."""
    from lightning_pipe.policy.data import TupleTable

    rows = list(csv.DictReader((root / "log.csv").read_text().splitlines()))
    val_loss = [float(r["val_loss"]) for r in rows]
    kept = summary["kept_epoch"]
    assert kept == 1 + int(np.argmin(val_loss))
    tuples = TupleTable(root / "tuples.parquet", params)
    scalars = tuples.scalars()
    frames = {n: int(v["frames"]) for n, v in tuples.metadata["sequences"].items()}
    _, val = split_rows(scalars, frames, params.validation_fraction)
    assert len(val) > 0
    batch = tuples.rows(val)
    model, _ = load_policy(root / "p.pt")
    with torch.no_grad():
        logits = model(torch.from_numpy(batch["image"]).permute(0, 3, 1, 2),
                       torch.from_numpy(batch["previous_level"].astype(np.float32)))
    log_q = torch.log_softmax(logits.double(), dim=1).numpy()
    soft = soft_targets(batch["regret"], summary["regret_temperature"])
    weight = batch["multiplicity"].astype(np.float64)
    expected = float((weight * -(soft * log_q).sum(axis=1)).sum() / weight.sum())
    assert val_loss[kept - 1] == pytest.approx(expected, rel=1e-3)
    picked = batch["regret"][np.arange(len(val)), logits.argmax(1).numpy()]
    assert float(rows[kept - 1]["val_regret"]) == pytest.approx(
        float((weight * picked).sum() / weight.sum()), rel=1e-3, abs=1e-6)


def test_command_line_tuples_with_scores(tmp_path):
    import json

    from lightning_pipe.cli import main

    params = json.dumps(tiny_params(epochs=3, targets="held_regret").to_json())
    a = write_sequence(tmp_path, "a", 12)
    scores, _ = write_oracle_with_scores(a)
    base = ["policy-tuples", "--sequence", "a", str(a.decomposition), str(a.schedule),
            "--params", params]
    out = tmp_path / "tuples.parquet"
    assert main(base + ["--out", str(tmp_path / "x.parquet")]) == 2  # held_regret needs scores
    assert main(base + ["--scores", "b", str(scores), "--out", str(tmp_path / "x.parquet")]) == 2
    assert not (tmp_path / "x.parquet").exists()
    assert main(base + ["--scores", "a", str(scores), "--out", str(out)]) == 0
    clid = tiny_clid_checkpoint(tmp_path / "clid.pt")
    assert main(["policy-train", "--tuples", str(out), "--clid", str(clid), "--out",
                 str(tmp_path / "p.pt"), "--log-csv", str(tmp_path / "log.csv"),
                 "--params", params]) == 0
    with pytest.raises(ConfigError, match="policy.label_smoothing"):
        tiny_params(targets="held_regret", label_smoothing=0.1)
    with pytest.raises(ConfigError, match="policy.targets"):
        tiny_params(targets="regret")
