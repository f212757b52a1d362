"""CLID's learning curve from its two training logs (written by clid-train's own writer)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.cli import main
from lightning_pipe.clid.train import write_log_csv
from lightning_pipe.errors import InputError
from lightning_pipe.report.learning_curve import (
    learning_curve,
    read_training_log,
    smoothed_loss,
    write_learning_curve,
)


def rows(stage: str, steps: int, seconds_per_step: float, probe_every: int = 0,
         psnr0: float = 20.0) -> list[dict]:
    out = []
    for step in range(steps):
        row = {"stage": stage, "step": step, "lr": 1e-3, "total": 1.0 / (step + 1), "rec": 0.1,
               "amb": 0.1, "amb_log": 0.1, "zero": 0.0, "cons": 0.1,
               "elapsed_s": seconds_per_step * (step + 1)}
        if probe_every and ((step + 1) % probe_every == 0 or step == steps - 1):
            row.update(heldout_psnr=psnr0 + step / 100, heldout_ssim=0.8,
                       heldout_psnr_clean=psnr0 + 0.5 + step / 100, heldout_ssim_clean=0.85)
        out.append(row)
    return out


@pytest.fixture
def logs(tmp_path):
    pre, fine = tmp_path / "pretrain_log.csv", tmp_path / "finetune_log.csv"
    write_log_csv(pre, rows("pretrain", 30, 0.5))
    write_log_csv(fine, rows("finetune", 50, 0.25, probe_every=20))
    return pre, fine


def test_the_curve_counts_pretraining_steps_and_seconds(logs):
    pre, fine = read_training_log(logs[0], "pretrain"), read_training_log(logs[1], "finetune")
    curve = learning_curve(pre, fine)
    assert curve["finetune_step"].tolist() == [20, 40, 50]  # every 20 and the last step
    assert curve["total_steps"].tolist() == [50, 70, 80]
    assert curve["training_s"].tolist() == pytest.approx([15.0 + 5.0, 15.0 + 10.0, 15.0 + 12.5])
    assert curve["psnr"].tolist() == pytest.approx([20.19, 20.39, 20.49])
    assert math.isnan(curve["gain_db"].iloc[0])
    assert curve["gain_db"].iloc[1:].tolist() == pytest.approx([0.2, 0.1])


def test_the_command_writes_table_and_figure_and_says_what_the_second_half_bought(logs, tmp_path):
    stem, figure = tmp_path / "out" / "learning_curve", tmp_path / "fig" / "curve.png"
    assert main(["learning-curve", "--pretrain-log", str(logs[0]), "--finetune-log",
                 str(logs[1]), "--out", str(stem), "--figure", str(figure)]) == 0
    table = pd.read_csv(stem.with_suffix(".csv"))
    assert len(table) == 3
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    caption = stem.with_suffix(".md").read_text().splitlines()[0]
    # halfway probe: step 20 (<= 25); the last: 50 -> 20.49 - 20.19
    assert "steps 20–50" in caption and "+0.30 dB" in caption
    assert "pre-training 30 steps in 15 s" in caption


def test_a_log_without_probes_is_refused_naming_the_file(tmp_path, logs):
    fine = tmp_path / "no_probe.csv"
    write_log_csv(fine, rows("finetune", 10, 0.1))
    stem, figure = tmp_path / "lc", tmp_path / "lc.png"
    with pytest.raises(InputError, match="no_probe.csv.*curve_every"):
        write_learning_curve(logs[0], fine, stem, figure)
    assert not figure.exists() and not stem.with_suffix(".csv").exists()


@pytest.mark.parametrize("damage, message", [
    (lambda df: df.drop(columns=["heldout_psnr"]), "lacks column.*heldout_psnr"),
    (lambda df: df.iloc[0:0], "no steps"),
    (lambda df: df.assign(stage="pretrain"), "expected a finetune log"),
    (lambda df: df.assign(elapsed_s=np.nan), "elapsed_s holds a missing"),
    (lambda df: df.iloc[::-1], "not strictly increasing"),
])
def test_bad_logs_are_refused_naming_the_file(tmp_path, logs, damage, message):
    bad = tmp_path / "bad_log.csv"
    damage(pd.read_csv(logs[1])).to_csv(bad, index=False)
    with pytest.raises(InputError, match=f"bad_log.csv.*{message}"):
        read_training_log(bad, "finetune")


def test_a_file_that_is_no_csv_is_refused(tmp_path):
    bad = tmp_path / "model.pt"
    bad.write_bytes(b"\x80\x04\x95PK\x03\x04" + bytes(range(256)))
    with pytest.raises(InputError, match="model.pt"):
        read_training_log(bad, "finetune")


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=200), st.integers(1, 60))
def test_the_smoothed_loss_is_a_trailing_mean_within_the_window(values, window):
    smooth = smoothed_loss(pd.DataFrame({"total": values}), window)
    assert len(smooth) == len(values)
    for i in (0, len(values) // 2, len(values) - 1):
        chunk = values[max(0, i - window + 1):i + 1]
        assert smooth[i] == pytest.approx(sum(chunk) / len(chunk), abs=1e-6)
