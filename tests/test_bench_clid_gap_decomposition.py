"""bench/clid_gap_decomposition.py: each variant removes exactly its part of CLID's error.

The exact split relights a capture to the truth, the per-image scale undoes a constant
factor on ρ (and only that), the clipped variant touches only the clipped pixels, and the
summary's 'All' row is the mean over every transition.
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import clid_gap_decomposition as gap  # noqa: E402


def _scene(seed: int = 0, shape: tuple[int, int] = (16, 20)) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    ambient = rng.uniform(0.01, 0.3, (*shape, 3)).astype(np.float32)
    light = rng.uniform(0.05, 0.6, (*shape, 3)).astype(np.float32)
    return ambient, light


@given(factor=st.floats(0.01, 100.0), seed=st.integers(0, 50))
@settings(max_examples=30, deadline=None)
def test_image_scale_undoes_a_constant_factor_on_rho(factor: float, seed: int):
    ambient, light = _scene(seed)
    rho_true = ambient / light
    valid = np.ones_like(rho_true, dtype=bool)
    scale = gap.image_scale(rho_true * factor, rho_true, valid)
    assert scale == pytest.approx(1.0 / factor, rel=1e-4)


def test_image_scale_ignores_invalid_pixels_and_is_neutral_without_any():
    rho = np.full((4, 4, 3), 0.5)
    truth = rho.copy()
    truth[0] = 1e6  # only invalid pixels disagree
    valid = np.ones_like(rho, dtype=bool)
    valid[0] = False
    assert gap.image_scale(rho, truth, valid) == pytest.approx(1.0)
    assert gap.image_scale(rho, truth, np.zeros_like(valid)) == 1.0


@pytest.mark.parametrize(("k_in", "k_out"), [(0.5, 0.0), (0.5, 1.0), (1.0, 0.5), (0.25, 0.5)])
def test_resplit_with_the_true_ratio_relights_to_the_truth(k_in: float, k_out: float):
    ambient, light = _scene()
    total = ambient + k_in * light
    relit = gap.resplit(total, ambient / light, k_in, k_out)
    np.testing.assert_allclose(relit, np.clip(ambient + k_out * light, 0.0, 1.0), atol=1e-5)


def test_resplit_to_the_input_level_returns_the_capture_for_any_ratio():
    ambient, light = _scene(3)
    total = np.clip(ambient + 0.5 * light, 0.0, 1.0)
    wrong_rho = np.random.default_rng(1).uniform(0.0, 5.0, total.shape)
    np.testing.assert_allclose(gap.resplit(total, wrong_rho, 0.5, 0.5), total, atol=1e-6)


def test_variants_remove_only_their_own_part_of_the_error():
    ambient, light = _scene(7)
    k_in, k_out = 0.5, 0.0
    rho_true = ambient / light
    total = ambient + k_in * light
    rho_pred = rho_true * 4.0  # a pure image-level error
    clipped = np.zeros(total.shape[:2], dtype=bool)
    clipped[:3, :4] = True
    clid = gap.resplit(total, rho_pred, k_in, k_out)
    clean = np.clip(ambient + k_out * light, 0.0, 1.0)
    images = gap.variant_images(total, rho_pred, rho_true, clipped, clid, clean, k_in, k_out)
    assert set(images) == set(gap.VARIANTS)
    assert images["CLID"] is clid
    np.testing.assert_allclose(images["exact"], clean, atol=1e-5)
    # One factor is CLID's whole error here, so the scaled split is the exact one.
    np.testing.assert_allclose(images["scale"], images["exact"], atol=1e-5)
    # 'clipped' replaces the clipped pixels by the clean target and keeps CLID elsewhere.
    np.testing.assert_array_equal(images["clipped"][clipped], clean[clipped])
    np.testing.assert_array_equal(images["clipped"][~clipped], clid[~clipped])
    np.testing.assert_array_equal(images["scale+clipped"][clipped], clean[clipped])


def test_metric_pair_is_perfect_for_identical_images_and_worse_for_noise():
    ambient, light = _scene(2)
    image = np.clip(ambient + 0.5 * light, 0.0, 1.0)
    noisy = np.clip(image + np.random.default_rng(0).normal(0, 0.05, image.shape), 0.0, 1.0)
    for space in ("gamma", "linear"):
        psnr, ssim = gap.metric_pair(image, image, space)
        assert psnr == gap.ev.PSNR_CAP_DB
        assert ssim == pytest.approx(1.0)
        psnr_noisy, ssim_noisy = gap.metric_pair(noisy, image, space)
        assert psnr_noisy < psnr and ssim_noisy < 1.0


def _pairs() -> pd.DataFrame:
    rows = []
    for transition, psnr in (("50→0", 20.0), ("50→100", 30.0)):
        for scene in ("a", "b"):
            rows.append({"variant": "CLID", "space": "gamma", "scene": scene,
                         "transition": transition, "psnr": psnr, "ssim": 0.5})
    return pd.DataFrame(rows)


def test_summary_puts_the_mean_over_all_transitions_beside_each():
    table = gap.summary(_pairs())
    assert table.loc[("gamma", "CLID", "All"), "psnr"] == 25.0
    assert table.loc[("gamma", "CLID", "50→0"), "psnr"] == 20.0


def test_main_prints_both_spaces_and_writes_the_pairs(tmp_path: Path, capsys):
    pairs = pd.concat([_pairs(), _pairs().assign(space="linear")])
    out = tmp_path / "pairs.csv"
    assert gap.main(["--root", str(tmp_path), "--pairs-out", str(out)],
                    run=lambda root, config, spaces: pairs) == 0
    printed = capsys.readouterr().out
    assert "== gamma space" in printed and "== linear space" in printed
    assert len(pd.read_csv(out)) == len(pairs)
