"""Behaviour cloning of the oracle: cross-entropy on policy tuples, seeded, logged per epoch.

With a frozen encoder (default) the pooled CLID features of every tuple are computed once,
streaming over the tuple table, and only the small head is trained on them: the whole run
fits the 2-core CPU budget. With ``finetune_encoder`` the encoder is trained too (lower
learning rate), streaming shuffled row groups each epoch so memory stays bounded.

Each row of the tuple table is a distinct observation standing for ``multiplicity``
(stride) tuples; its loss is weighted by that count, so training sees the multi-stride
mixture. Class imbalance: oracle schedules sit on a few levels for long stretches, so the
loss may also be weighted by clipped inverse class frequency (``class_weighting:
inverse_frequency``; off by default, since no measurement justified it, docs/oracle.md);
optional label smoothing is separate (``label_smoothing``).

Targets. The paper clones the oracle's level (``targets: oracle_level``): cross-entropy on
the level index charges a 0 % where 50 % was right exactly as much as a 40 %, although a
held-command policy pays for the first with a dark decision interval. ``held_regret``
trains on a soft target instead, ``q(k) ∝ exp(−R(k)/τ)``, with R each level's regret under
the oracle's own energy for the decision the tuple stands for (policy/data.py). τ is not
a free number in energy units: it is set on the training tuples so that the target's
largest probability averages ``regret_target_mass``. The argmin of R is the best level
(0 regret); accuracy is still reported against the oracle's level. ``held_regret`` is the
default: measured in docs/oracle.md ("ILC trained on regret"), it cut the regret of the
policy's decisions on the paper's training tuples from 0.213 to 0.064, and to 0.046 with
``observations: every_level`` (the oracle's own level at t scores 0.182 there: it is not
the best held decision from every previous level).

The kept checkpoint is the epoch of lowest validation loss, and that loss is the one
training minimises: against the soft target under ``held_regret`` (selecting by the hard
oracle-level cross-entropy instead kept the epoch that imitated best, not the one that
decided best, for a loss nothing trained). Validation weighs every level alike. The log
also carries ``val_regret``, the mean regret of the policy's own validation choices.
"""

from __future__ import annotations

import csv
import io
import logging
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from lightning_pipe.atomic import write_text_atomic
from lightning_pipe.clid.checkpoint import load_encoder
from lightning_pipe.digest import file_sha256
from lightning_pipe.errors import InputError
from lightning_pipe.policy.checkpoint import policy_config, save_policy
from lightning_pipe.policy.data import TupleTable
from lightning_pipe.policy.model import IlluminationPolicy, parameter_count
from lightning_pipe.policy.params import PolicyParams

log = logging.getLogger(__name__)

MAX_CLASS_WEIGHT = 10.0
LOG_COLUMNS = ("epoch", "train_loss", "train_accuracy", "val_loss", "val_accuracy", "val_regret",
               "learning_rate", "seconds")


def class_weights(targets: np.ndarray, num_levels: int, mode: str,
                  multiplicity: np.ndarray | None = None) -> np.ndarray:
    """Per-class loss weights; mean weight per training tuple is 1.

    ``inverse_frequency``: w_c ∝ 1 / n_c for classes present (n_c counts tuples, i.e.
    rows weighted by ``multiplicity``), clipped to ``MAX_CLASS_WEIGHT`` times the smallest
    weight (a class seen twice must not dominate); absent classes get weight 0.
    """
    counts = np.bincount(np.asarray(targets, dtype=np.int64), weights=multiplicity,
                         minlength=num_levels)[:num_levels]
    weights = np.zeros(num_levels, dtype=np.float64)
    present = counts > 0
    if mode == "none":
        weights[present] = 1.0
    else:
        weights[present] = 1.0 / counts[present]
        weights = np.minimum(weights, MAX_CLASS_WEIGHT * weights[present].min())
    weights *= counts.sum() / max(float((weights * counts).sum()), 1e-12)
    return weights.astype(np.float32)


def split_rows(scalars: dict[str, np.ndarray], frames_per_sequence: dict[str, int],
               fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Train / validation rows: the last ``fraction`` of each sequence's frames is validation.

    A time split, not a random one: neighbouring frames are near-duplicates, so a random
    split would measure memorisation.
    """
    rows = np.arange(len(scalars["frame_index"]))
    if fraction <= 0:
        return rows, rows[:0]
    sequence = np.asarray(scalars["sequence"]).astype(str)
    cut = np.array([int(np.floor((1.0 - fraction) * frames_per_sequence[s])) for s in sequence])
    val = scalars["frame_index"] >= cut
    return rows[~val], rows[val]


def soft_targets(regret: np.ndarray, temperature: float) -> np.ndarray:
    """(N, K) float32 Boltzmann targets ``exp(−R/τ)`` normalised per row (R >= 0, min 0)."""
    r = np.asarray(regret, np.float64)
    z = -(r - r.min(axis=1, keepdims=True)) / temperature
    q = np.exp(z)
    out: np.ndarray = (q / q.sum(axis=1, keepdims=True)).astype(np.float32)
    return out


def regret_temperature(regret: np.ndarray, weight: np.ndarray, mass: float) -> float:
    """τ at which the (weighted) mean largest probability of :func:`soft_targets` is ``mass``.

    That mean falls monotonically from the share of rows with one best level (τ → 0) to
    1/K (τ → ∞), so a bisection on log τ finds it; a mass outside that span is an error.
    """
    r = np.asarray(regret, np.float64)
    w = np.asarray(weight, np.float64)
    positive = r[r > 0]
    if positive.size == 0:
        raise InputError("policy.targets", "every tuple's regret is 0: held_regret has "
                                           "nothing to grade the levels by")

    def mean_top(tau: float) -> float:
        return float(np.average(soft_targets(r, tau).max(axis=1), weights=w))

    scale = float(np.median(positive))
    lo, hi = np.log(scale * 1e-6), np.log(scale * 1e6)
    top_lo, top_hi = mean_top(float(np.exp(lo))), mean_top(float(np.exp(hi)))
    if not top_hi < mass < top_lo:
        raise InputError("policy.regret_target_mass", f"{mass} is outside the masses the "
                                                      f"training regrets reach "
                                                      f"({top_hi:.3f}..{top_lo:.3f})")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mean_top(float(np.exp(mid))) > mass:
            lo = mid
        else:
            hi = mid
    return float(np.exp(0.5 * (lo + hi)))


class WeightedCrossEntropy(nn.Module):
    """Cross-entropy with class weights and per-row weights (multiplicities).

    Normalised by the total weight, so it equals the class-weighted mean over the tuples
    the rows stand for. With ``soft`` (N, K) the target is that distribution (the class
    weight is still the oracle level's).
    """

    def __init__(self, class_weight: torch.Tensor, label_smoothing: float = 0.0):
        super().__init__()
        self.class_weight: torch.Tensor
        self.register_buffer("class_weight", class_weight)
        self.label_smoothing = label_smoothing

    def forward(self, logits: torch.Tensor, target: torch.Tensor, row_weight: torch.Tensor,
                soft: torch.Tensor | None = None) -> torch.Tensor:
        if soft is None:
            per_row = nn.functional.cross_entropy(logits, target, weight=self.class_weight,
                                                  reduction="none",
                                                  label_smoothing=self.label_smoothing)
        else:
            per_row = -(soft * nn.functional.log_softmax(logits, dim=1)).sum(dim=1) \
                * self.class_weight[target]
        total = (self.class_weight[target] * row_weight).sum().clamp(min=1e-12)
        return (per_row * row_weight).sum() / total


@torch.no_grad()
def extract_features(model: IlluminationPolicy, tuples: TupleTable, batch_size: int = 32
                     ) -> dict[str, torch.Tensor]:
    """Pooled features, previous levels, targets and multiplicities of every row (streamed)."""
    model.eval()
    out: dict[str, list[torch.Tensor]] = {"features": [], "previous": [], "target": [],
                                          "multiplicity": []}
    with tqdm(total=len(tuples), desc="policy features", unit="obs", leave=False) as bar:
        for batch in tuples.iter_batches(batch_size):
            image = torch.from_numpy(batch["image"]).permute(0, 3, 1, 2)
            p = torch.from_numpy(batch["previous_level"].astype(np.float32)).view(-1, 1)
            out["features"].append(model.features(image, p))
            out["previous"].append(p)
            out["target"].append(torch.from_numpy(batch["target_index"].astype(np.int64)))
            out["multiplicity"].append(torch.from_numpy(batch["multiplicity"].astype(np.float32)))
            if "regret" in batch:
                out.setdefault("regret", []).append(torch.from_numpy(batch["regret"]))
            bar.update(len(p))
    return {k: torch.cat(v) for k, v in out.items()}


def _shuffled_row_batches(rows: np.ndarray, batch_size: int, rng: np.random.Generator,
                          group: int = 64, buffer_groups: int = 8) -> Iterator[np.ndarray]:
    """Row numbers in a bounded-memory shuffle: random chunks of the table, mixed in a buffer."""
    chunks = [rows[(rows >= g) & (rows < g + group)] for g in range(0, int(rows.max()) + 1, group)]
    chunks = [c for c in chunks if len(c)]
    order = rng.permutation(len(chunks))
    for start in range(0, len(order), buffer_groups):
        pool = np.concatenate([chunks[i] for i in order[start:start + buffer_groups]])
        pool = pool[rng.permutation(len(pool))]
        for b in range(0, len(pool), batch_size):
            yield np.sort(pool[b:b + batch_size])


def _loss_and_accuracy(logits: torch.Tensor, target: torch.Tensor, weight: torch.Tensor,
                       loss_fn: WeightedCrossEntropy, soft: torch.Tensor | None = None,
                       regret: torch.Tensor | None = None) -> np.ndarray:
    """(loss·norm, correct tuples, norm, tuples, regret·tuples) of a batch, for weighted
    means over batches (norm = Σ class weight · multiplicity, the loss's own normaliser).

    ``soft`` makes the loss the one training minimises (held_regret); ``regret`` (N, K)
    adds the regret of the level the policy picks, 0 without it."""
    norm = float((loss_fn.class_weight[target] * weight).sum())
    choice = logits.argmax(1)
    correct = float(((choice == target).float() * weight).sum())
    picked = 0.0 if regret is None else float(
        (regret.double().gather(1, choice.view(-1, 1)).view(-1) * weight.double()).sum())
    return np.array([float(loss_fn(logits, target, weight, soft)) * norm, correct, norm,
                     float(weight.sum()), picked])


def _means(sums: np.ndarray, with_regret: bool) -> tuple[float, float, float]:
    """(loss, accuracy, regret per tuple) from summed :func:`_loss_and_accuracy` rows."""
    regret = sums[4] / max(sums[3], 1e-12) if with_regret else float("nan")
    return sums[0] / max(sums[2], 1e-12), sums[1] / max(sums[3], 1e-12), regret


def _evaluate_head(model: IlluminationPolicy, data: dict[str, torch.Tensor], rows: torch.Tensor,
                   loss_fn: WeightedCrossEntropy, regret: torch.Tensor | None
                   ) -> tuple[float, float, float]:
    """(loss, accuracy, regret) on ``rows`` from the cached features; the loss is against
    the soft target when ``data`` holds one (what training minimises)."""
    if len(rows) == 0:
        return float("nan"), float("nan"), float("nan")
    model.eval()
    with torch.no_grad():
        logits = model.head(data["features"][rows], data["previous"][rows])
        sums = _loss_and_accuracy(logits, data["target"][rows], data["multiplicity"][rows],
                                  loss_fn, data["soft"][rows] if "soft" in data else None,
                                  None if regret is None else regret[rows])
    return _means(sums, regret is not None)


def _evaluate_images(model: IlluminationPolicy, tuples: TupleTable, rows: np.ndarray,
                     loss_fn: WeightedCrossEntropy, batch_size: int,
                     soft_of: Callable[[np.ndarray | None], torch.Tensor | None]
                     ) -> tuple[float, float, float]:
    """:func:`_evaluate_head` for a fine-tuned encoder, streaming the tuples' images."""
    if len(rows) == 0:
        return float("nan"), float("nan"), float("nan")
    model.eval()
    sums = np.zeros(5)
    with_regret = False
    with torch.no_grad():
        for b in range(0, len(rows), batch_size):
            batch = tuples.rows(rows[b:b + batch_size])
            logits = model(torch.from_numpy(batch["image"]).permute(0, 3, 1, 2),
                           torch.from_numpy(batch["previous_level"].astype(np.float32)))
            regret = batch.get("regret")
            with_regret = regret is not None
            sums += _loss_and_accuracy(logits,
                                       torch.from_numpy(batch["target_index"].astype(np.int64)),
                                       torch.from_numpy(batch["multiplicity"].astype(np.float32)),
                                       loss_fn, soft_of(regret),
                                       None if regret is None else torch.from_numpy(regret))
    return _means(sums, with_regret)


def train_policy(tuples_path: str | Path, clid_checkpoint: str | Path, params: PolicyParams,
                 output: str | Path, log_csv: str | Path) -> dict[str, Any]:
    """Train ILC on a tuple table; write the checkpoint and the per-epoch log CSV."""
    started = time.perf_counter()
    tuples = TupleTable(tuples_path, params)
    encoder = load_encoder(clid_checkpoint)
    torch.manual_seed(params.seed)
    model = IlluminationPolicy(encoder, params.num_levels, params.hidden, params.dropout)
    scalars = tuples.scalars()
    frames = {name: int(v["frames"]) for name, v in tuples.metadata.get("sequences", {}).items()}
    missing = set(np.asarray(scalars["sequence"]).astype(str)) - set(frames)
    if missing:
        raise InputError(tuples.path, f"metadata lacks frame counts of sequences {sorted(missing)}")
    train_rows, val_rows = split_rows(scalars, frames, params.validation_fraction)
    if len(train_rows) == 0:
        raise InputError(tuples.path, "no training tuples left after the validation split")
    targets = scalars["target_index"].astype(np.int64)
    multiplicity = scalars["multiplicity"].astype(np.float64)
    weights = class_weights(targets[train_rows], params.num_levels, params.class_weighting,
                            multiplicity[train_rows])
    loss_fn = WeightedCrossEntropy(torch.from_numpy(weights), params.label_smoothing)
    plain_loss = WeightedCrossEntropy(torch.from_numpy(weights))
    # Validation weighs every level alike: the training weights give a level that no training
    # row holds weight 0, and validation rows at it would then count for nothing, so the
    # checkpoint chosen on them could be any epoch.
    val_loss_fn = WeightedCrossEntropy(torch.ones(params.num_levels))
    if params.targets == "held_regret":
        if not tuples.has_regret:
            raise InputError(tuples.path, "policy.targets is held_regret but the tuples carry "
                                          "no regret (make them with --scores)")
        made_for = tuples.metadata.get("regret") or {}
        wanted = {"decision_interval": params.decision_interval,
                  "actuation_delay": params.actuation_delay}
        if {k: made_for.get(k) for k in wanted} != wanted:
            raise InputError(tuples.path, f"regrets were made for {made_for}, the config "
                                          f"decides with {wanted}")

    data = extract_features(model, tuples)
    regret_rows = data.pop("regret", None)
    temperature: float | None = None
    if params.targets == "held_regret" and regret_rows is not None:
        temperature = regret_temperature(regret_rows.numpy()[train_rows],
                                         multiplicity[train_rows], params.regret_target_mass)
        log.info("held_regret targets: temperature %.4g (mean top mass %.2f)", temperature,
                 params.regret_target_mass)

    def soft_of(regret_batch: np.ndarray | None) -> torch.Tensor | None:
        if temperature is None or regret_batch is None:
            return None
        return torch.from_numpy(soft_targets(np.asarray(regret_batch), temperature))

    soft = None if regret_rows is None else soft_of(regret_rows.numpy())
    if soft is not None:
        data["soft"] = soft
    model.head.set_standardisation(data["features"][train_rows])
    rng = np.random.default_rng(params.seed)
    generator = torch.Generator().manual_seed(params.seed)
    if params.finetune_encoder:
        groups = [{"params": model.encoder.parameters(), "lr": params.encoder_learning_rate},
                  {"params": model.head.parameters(), "lr": params.learning_rate}]
    else:
        for p in model.encoder.parameters():
            p.requires_grad_(False)
        groups = [{"params": model.head.parameters(), "lr": params.learning_rate}]
    optimiser = torch.optim.AdamW(groups, weight_decay=params.weight_decay)
    steps_per_epoch = int(np.ceil(len(train_rows) / params.batch_size))
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimiser, T_max=max(1, params.epochs * steps_per_epoch))
    train_t = torch.from_numpy(train_rows)
    val_t = torch.from_numpy(val_rows)
    log_rows: list[dict[str, Any]] = []
    best: tuple[float, int, dict[str, torch.Tensor]] | None = None
    for epoch in tqdm(range(1, params.epochs + 1), desc="policy epochs", leave=False):
        epoch_start = time.perf_counter()
        model.train()
        running = np.zeros(5)
        if params.finetune_encoder:
            for rows in _shuffled_row_batches(train_rows, params.batch_size, rng):
                batch = tuples.rows(rows)
                logits = model(torch.from_numpy(batch["image"]).permute(0, 3, 1, 2),
                               torch.from_numpy(batch["previous_level"].astype(np.float32)))
                target_b = torch.from_numpy(batch["target_index"].astype(np.int64))
                weight_b = torch.from_numpy(batch["multiplicity"].astype(np.float32))
                loss = loss_fn(logits, target_b, weight_b, soft_of(batch.get("regret")))
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                optimiser.step()
                scheduler.step()
                running += _loss_and_accuracy(logits.detach(), target_b, weight_b, plain_loss,
                                              soft_of(batch.get("regret")))
        else:
            order = train_t[torch.randperm(len(train_t), generator=generator)]
            for b in range(0, len(order), params.batch_size):
                rows_b = order[b:b + params.batch_size]
                loss = loss_fn(model.head(data["features"][rows_b], data["previous"][rows_b]),
                               data["target"][rows_b], data["multiplicity"][rows_b],
                               data["soft"][rows_b] if temperature is not None else None)
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                optimiser.step()
                scheduler.step()
        if params.finetune_encoder:
            # Running metrics of the epoch's batches: a second pass over the training
            # images would double the cost of an epoch.
            train_loss = running[0] / max(running[2], 1e-12)
            train_acc = running[1] / max(running[3], 1e-12)
            val_loss, val_acc, val_regret = _evaluate_images(model, tuples, val_rows,
                                                             val_loss_fn, params.batch_size,
                                                             soft_of)
        else:
            train_loss, train_acc, _ = _evaluate_head(model, data, train_t, plain_loss, None)
            val_loss, val_acc, val_regret = _evaluate_head(model, data, val_t, val_loss_fn,
                                                           regret_rows)
        # Plain Python numbers: the summary goes into a weights_only checkpoint.
        log_rows.append({"epoch": epoch, "train_loss": float(train_loss),
                         "train_accuracy": float(train_acc), "val_loss": float(val_loss),
                         "val_accuracy": float(val_acc), "val_regret": float(val_regret),
                         "learning_rate": float(optimiser.param_groups[-1]["lr"]),
                         "seconds": time.perf_counter() - epoch_start})
        log.debug("epoch %d: train loss %.4f acc %.3f, val loss %.4f acc %.3f", epoch,
                  train_loss, train_acc, val_loss, val_acc)
        if len(val_rows) and (best is None or val_loss < best[0]):
            best = (val_loss, epoch,
                    {k: v.detach().clone() for k, v in model.state_dict().items()})
    if best is not None:
        model.load_state_dict(best[2])
    model.eval()
    decision_regret = None
    if regret_rows is not None and not params.finetune_encoder:
        decision_regret = _decision_regret(model, data, regret_rows, train_t)
    seconds = time.perf_counter() - started
    summary = {
        "observations": len(tuples), "tuples": int(multiplicity.sum()),
        "train_tuples": int(multiplicity[train_rows].sum()),
        "val_tuples": int(multiplicity[val_rows].sum()),
        "class_counts": np.bincount(targets[train_rows], weights=multiplicity[train_rows],
                                    minlength=params.num_levels).astype(int).tolist(),
        "class_weights": [float(w) for w in weights],
        "parameters": parameter_count(model),
        "trainable_parameters": parameter_count(model.head) + (
            parameter_count(model.encoder) if params.finetune_encoder else 0),
        "final": log_rows[-1],
        "targets": params.targets, "regret_temperature": temperature,
        "train_decision_regret": decision_regret,
        "kept_epoch": best[1] if best is not None else params.epochs,
        "kept_by": "lowest validation loss" if best is not None else "last epoch",
        "train_seconds": seconds, "threads": torch.get_num_threads(),
    }
    write_log_csv(log_csv, log_rows)
    save_policy(output, model, policy_config(params, encoder.config),
                {"params": params.to_json(), "training": summary,
                 "clid_checkpoint": {"path": str(clid_checkpoint),
                                     "sha256": file_sha256(clid_checkpoint)}})
    summary["checkpoint_bytes"] = Path(output).stat().st_size
    log.info("policy: %d parameters (%d trained), %.1f s, final train acc %.3f, val acc %.3f, "
             "%.2f MB on disk", summary["parameters"], summary["trainable_parameters"], seconds,
             log_rows[-1]["train_accuracy"], log_rows[-1]["val_accuracy"],
             summary["checkpoint_bytes"] / 1e6)
    return summary


def _decision_regret(model: IlluminationPolicy, data: dict[str, torch.Tensor],
                     regret: torch.Tensor, rows: torch.Tensor) -> dict[str, float]:
    """Mean regret (oracle energy) per training tuple of the policy's choice, of the oracle's
    own level at t, of a uniformly random level, and of the best level (0)."""
    with torch.no_grad():
        choice = model.head(data["features"][rows], data["previous"][rows]).argmax(1)
    r = regret[rows].double()
    w = data["multiplicity"][rows].double()

    def mean(values: torch.Tensor) -> float:
        return float((values * w).sum() / w.sum().clamp(min=1e-12))

    picked = r.gather(1, choice.view(-1, 1)).view(-1)
    oracle = r.gather(1, data["target"][rows].view(-1, 1)).view(-1)
    return {"policy": mean(picked), "oracle_level": mean(oracle), "uniform": mean(r.mean(1)),
            "best": mean(r.min(1).values)}


def write_log_csv(path: str | Path, rows: Sequence[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(LOG_COLUMNS))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    write_text_atomic(path, buf.getvalue())
