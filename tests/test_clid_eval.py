"""Relighting fidelity metrics, Table I, the sequence check and the figure; the CLI."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
from fixtures.clid import write_mit_table, write_sequence_tables, write_static_table

from lightning_pipe.cli import main
from lightning_pipe.clid import evaluate as ev
from lightning_pipe.clid.checkpoint import save_checkpoint
from lightning_pipe.clid.cli import parse_sequence
from lightning_pipe.clid.config import ModelConfig
from lightning_pipe.clid.model import CLIDNet
from lightning_pipe.errors import ConfigError

H, W = 24, 32
TINY = {"model": {"depth": 2, "base_channels": 4},
        "pretrain": {"steps": 6, "batch_size": 2, "crop": [16, 16]},
        "finetune": {"steps": 6, "batch_size": 2, "crop": [16, 16], "heldout_fraction": 0.5},
        "eval": {"orb_features": 50, "figure_steps": 3}}


def test_pair_metrics_rank_predictions_sensibly():
    rng = np.random.default_rng(0)
    target = rng.uniform(0.05, 0.6, (24, 32, 3)).astype(np.float32)
    close = target + rng.normal(0, 0.005, target.shape).astype(np.float32)
    far = target + rng.normal(0, 0.05, target.shape).astype(np.float32)
    good, bad = ev.pair_metrics(close, target), ev.pair_metrics(far, target)
    assert good["psnr"] > bad["psnr"] + 10 and good["ssim"] > bad["ssim"]
    assert ev.pair_metrics(target * 1.1, target)["dlum"] == pytest.approx(10.0, rel=1e-4)
    # Identical (here: both saturated) images: PSNR capped instead of infinite.
    assert ev.pair_metrics(np.ones_like(target) * 2, np.ones_like(target))["psnr"] == ev.PSNR_CAP_DB


def test_naive_baseline_scales_by_level_ratio():
    img = np.full((2, 2, 3), 0.4, np.float32)
    np.testing.assert_allclose(ev.naive_relight(img, 0.5, 1.0), 0.8)
    np.testing.assert_allclose(ev.naive_relight(img, 0.25, 1.0), 1.0)  # clipped like the sensor
    np.testing.assert_array_equal(ev.naive_relight(img, 0.5, 0.0), 0.0)


def test_summary_has_all_then_each_transition():
    pairs = pd.DataFrame([
        {"method": "CLID", "scene": s, "transition": t, "psnr": p, "ssim": 0.9, "dlum": 5.0}
        for s, t, p in [("a", "50→100", 30.0), ("b", "50→100", 20.0), ("a", "50→0", 25.0)]])
    table = ev.summarise_fidelity(pairs, [(0.5, 1.0), (0.5, 0.0)])
    assert list(table["transition"]) == ["All", "50→100", "50→0"]
    assert table.iloc[0]["pairs"] == 3 and table.iloc[0]["psnr_db"] == pytest.approx(25.0)
    assert table.iloc[1]["psnr_db_std"] == pytest.approx(5.0)


def test_sequence_rows_give_percentage_change():
    relit = {"CLID": {0.0: {"keypoints": 90.0, "intensity": 0.11}}}
    refs = {0.0: {"keypoints": 100.0, "intensity": 0.10}}
    row = ev.sequence_rows("s", relit, refs)[0]
    assert row["keypoints_change_pct"] == pytest.approx(-10.0)
    assert row["intensity_change_pct"] == pytest.approx(10.0)
    df = ev.with_means(ev.sequence_rows("s", relit, refs) + ev.sequence_rows("t", relit, refs))
    assert list(df["sequence"]) == ["s", "t", "mean"]


def test_sequence_check_records_relit_frames_as_a_real_capture_would_be():
    """With the exact split of a dim scene, the recorded relit 0 % frame matches a real 0 %
    capture of the same scene in mean intensity (clipped read noise included), and its
    frames are the ones SLAM's relit source records (same seed, frame and level)."""
    from lightning_pipe.capture import capture_linear, capture_rng, relit_capture
    from lightning_pipe.sensor import SensorModel

    sensor = SensorModel()
    rng = np.random.default_rng(5)
    n, h, w = 3, 48, 64
    ambient = rng.uniform(0.0, 0.004, (n, h, w, 3)).astype(np.float32)  # a dark room
    light = rng.uniform(0.1, 0.6, (n, h, w, 1)).astype(np.float32)
    colour = np.ones(3, np.float32)
    frames = np.array([4, 5, 6])
    captures = np.stack([capture_linear(ambient[i] + 0.5 * light[i], sensor,
                                        capture_rng(9, int(f), 0.5, 7)) for i, f in enumerate(frames)])
    levels = np.full(n, 0.5, np.float32)
    real0 = np.mean([ev.mean_intensity(capture_linear(ambient[i], sensor, capture_rng(9, int(f), 0.0, 7)))
                     for i, f in enumerate(frames)])
    camera = ev.SequenceCamera(sensor=sensor, seed=3, carried_level=None)
    stats = ev.relit_stats(iter([(frames, captures, levels, ambient, light)]), colour, [0.0], 50,
                           camera)
    assert set(stats) == {"CLID", "CLID noise-free", "naive"}
    recorded, smooth = stats["CLID"][0.0]["intensity"], stats["CLID noise-free"][0.0]["intensity"]
    assert recorded == pytest.approx(real0, rel=0.05)
    clid, _ = ev._recorded(camera, frames, 0.0, ambient, light, colour, np.zeros_like(captures),
                           captures)
    for i, f in enumerate(frames):
        np.testing.assert_array_equal(clid[i], relit_capture(ambient[i], light[i], colour, 0.0,
                                                             None, sensor, capture_rng(3, int(f), 0.0)))
    assert float(np.std(clid - ambient)) > 0.5 * sensor.read_noise_e / sensor.full_well_e  # noisy
    without = ev.relit_stats(iter([(frames, captures, levels, ambient, light)]), colour, [0.0], 50)
    assert set(without) == {"CLID", "naive"}
    assert without["CLID"][0.0]["intensity"] == pytest.approx(smooth)


def test_parse_sequence_spec():
    assert parse_sequence("lab=a.parquet,b.parquet,c.parquet")[0] == "lab"
    for bad in ("lab", "lab=a,b", "=a,b,c", "lab=a,,c"):
        with pytest.raises(ConfigError, match="--sequences"):
            parse_sequence(bad)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("clid_eval")
    write_mit_table(d / "mit.parquet", 2, H, W, seed=1)
    write_static_table(d / "static.parquet", 4, H, W, seed=2)
    seq = write_sequence_tables(d / "seq", 4, H, W, seed=3)
    return d, seq


def test_command_line_end_to_end(data, tmp_path):
    d, seq = data
    params = json.dumps(TINY)
    assert main(["clid-train", "--mit", str(d / "mit.parquet"), "--out", str(tmp_path / "pre.pt"),
                 "--log-csv", str(tmp_path / "pre.csv"), "--params", params]) == 0
    assert main(["clid-train", "--static", str(d / "static.parquet"), "--init",
                 str(tmp_path / "pre.pt"), "--out", str(tmp_path / "model.pt"),
                 "--log-csv", str(tmp_path / "ft.csv"), "--params", params]) == 0
    assert main(["relight", "--model", str(tmp_path / "model.pt"), "--frames",
                 str(seq["capture"]), "--out", str(tmp_path / "relit" / "s.parquet"),
                 "--params", params]) == 0
    spec = f"s={seq['capture']},{seq['ref000']},{seq['ref100']}"
    out = tmp_path / "tables"
    assert main(["relight-eval", "--model", str(tmp_path / "model.pt"), "--static",
                 str(d / "static.parquet"), "--sequences", spec, "--out-dir", str(out),
                 "--figure", str(tmp_path / "fig" / "relighting.png"), "--params", params]) == 0
    for name in ("relighting", "relighting_sequences"):
        for ext in ("csv", "md", "tex"):
            assert (out / f"{name}.{ext}").stat().st_size > 0
    table = pd.read_csv(out / "relighting.csv")
    methods = list(dict.fromkeys(table["method"]))
    assert methods == ["CLID", "naive (level ratio)", "ground truth A + k·S",
                       "ground truth, one-channel S_F (format ceiling)"]
    assert set(table["transition"]) == {"All", "25→50", "50→100", "100→50", "75→25", "50→0", "100→0"}
    heldout = table[(table["method"] == "CLID") & (table["transition"] == "All")]["pairs"].item()
    assert heldout == 2 * 6  # two held-out scenes, six transitions
    gt = table[table["method"] == "ground truth A + k·S"].set_index("transition")
    naive = table[table["method"] == "naive (level ratio)"].set_index("transition")
    assert (gt["psnr_db"] > naive["psnr_db"]).all()  # the exact decomposition is the ceiling
    assert naive.loc["50→0", "dlum_pct"] == pytest.approx(100.0)
    seq_table = pd.read_csv(out / "relighting_sequences.csv")
    assert set(seq_table["sequence"]) == {"s", "mean"} and set(seq_table["method"]) == {"CLID", "CLID noise-free", "naive"}
    assert (tmp_path / "fig" / "relighting.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Both targets are reported, each labelled; the exact decomposition is exact on the clean one.
    assert {"ssim", "ssim_vs_noise_free", "psnr_db_vs_noise_free"} <= set(table.columns)
    assert (gt["psnr_db_vs_noise_free"] > gt["psnr_db"]).all()
    physics = pd.read_csv(out / "relighting_consistency.csv").set_index("method")
    assert physics.loc["ground truth A + k·S", "rho_disagreement_median"] == pytest.approx(0.0)
    assert physics.loc["ground truth A + k·S", "share_monotone_frac"] == 1.0
    assert 0.0 <= physics.loc["CLID", "rho_disagreement_median"] <= 2.0
    # A checkpoint of another config is refused by relight and relight-eval, nothing written.
    other = json.dumps({**TINY, "model": {**TINY["model"], "head": "direct"}})
    assert main(["relight", "--model", str(tmp_path / "model.pt"), "--frames",
                 str(seq["capture"]), "--out", str(tmp_path / "x" / "s.parquet"),
                 "--params", other]) == 2
    assert main(["relight-eval", "--model", str(tmp_path / "model.pt"), "--static",
                 str(d / "static.parquet"), "--out-dir", str(tmp_path / "y"),
                 "--params", other]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_eval_refuses_bad_inputs_before_writing(data, tmp_path, capsys):
    d, seq = data
    torch.manual_seed(0)
    save_checkpoint(tmp_path / "m.pt", CLIDNet(ModelConfig(depth=1, base_channels=2)), {})
    out = tmp_path / "tables"
    spec = f"s={seq['capture']},{d / 'static.parquet'},{seq['ref100']}"  # a static table as ref
    code = main(["relight-eval", "--model", str(tmp_path / "m.pt"), "--static",
                 str(d / "static.parquet"), "--sequences", spec, "--out-dir", str(out),
                 "--params", '{"model": {"depth": 1, "base_channels": 2}}'])
    assert code == 2 and not out.exists()
    code = main(["relight-eval", "--model", str(tmp_path / "m.pt"), "--static",
                 str(d / "static.parquet"), "--out-dir", str(out), "--params",
                 '{"eval": {"bogus": 1}}'])
    assert code == 2 and not out.exists()
    # a checkpoint of another architecture than the params' model (issue 13)
    code = main(["relight-eval", "--model", str(tmp_path / "m.pt"), "--static",
                 str(d / "static.parquet"), "--out-dir", str(out)])
    assert code == 2 and not out.exists()
    assert "another architecture" in capsys.readouterr().err


def _sim_scene(seed: int):
    from lightning_pipe.sim.procedural import still_views

    (_, ambient, light), = still_views(1, seed, 32, 24, "static")
    return ambient, light


@pytest.mark.parametrize("seed", range(6))
def test_true_decomposition_is_consistent_across_levels_on_simulator_scenes(seed):
    """The property the relighting model must learn: ρ = A/(S_F·C_F) is one map per scene
    whatever the capture level, and the ambient share rises as k falls."""
    ambient, light = _sim_scene(seed)
    levels = ev.CONSISTENCY_LEVELS
    captures = [np.clip(ambient + k * light, 0, 1) for k in levels]
    got = ev.scene_consistency([ambient] * 3, [light] * 3, np.ones(3), captures, levels)
    assert got["rho_disagreement"] == pytest.approx(0.0, abs=1e-9)
    assert got["share_monotone"] == 1.0 and got["share_25"] > got["share_50"] > got["share_100"]


@pytest.mark.parametrize("seed", range(3))
def test_consistency_flags_a_level_dependent_decomposition(seed):
    """A model that explains the capture with a share that ignores k (here: the naive
    'ambient = a fixed 10 % of the capture') gives a ρ that moves with k."""
    ambient, light = _sim_scene(seed)
    levels = ev.CONSISTENCY_LEVELS
    captures = [np.clip(ambient + k * light, 0, 1) for k in levels]
    ambients = [0.1 * c for c in captures]
    lights = [0.9 * c / k for c, k in zip(captures, levels, strict=True)]
    got = ev.scene_consistency(ambients, lights, np.ones(3), captures, levels)
    assert got["rho_disagreement"] > 0.3 and got["share_monotone"] == 0.0


def test_untrained_ambient_ratio_model_gives_valid_consistency_numbers():
    torch.manual_seed(0)
    model = CLIDNet(ModelConfig(depth=2, base_channels=4)).eval()
    ambient, light = _sim_scene(0)
    levels = np.asarray(ev.CONSISTENCY_LEVELS, dtype=np.float32)
    captures = np.stack([np.clip(ambient + k * light, 0, 1) for k in levels])
    from lightning_pipe.clid.infer import decompose

    a, s = decompose(model, captures, levels)
    got = ev.scene_consistency(list(a), list(s), model.light_colour.detach().numpy(),
                               list(captures), list(levels))
    assert 0.0 <= got["rho_disagreement"] <= 2.0
    assert all(0.0 <= got[f"share_{p}"] <= 1.0 + 1e-6 for p in (25, 50, 100))


@pytest.mark.parametrize("seed", range(3))
def test_ambient_ratio_share_rises_as_k_falls_on_simulator_scenes(seed):
    """By construction for the ambient-ratio head, whatever its weights: one decomposition
    relit to 100/50/25 % gives an ambient share that rises as k falls."""
    from lightning_pipe.clid.infer import decompose
    from lightning_pipe.relight import relight

    torch.manual_seed(seed)
    model = CLIDNet(ModelConfig(depth=2, base_channels=4)).eval()
    ambient, light = _sim_scene(seed)
    capture = np.clip(ambient + 0.5 * light, 0, 1)
    a, s = decompose(model, capture[None], np.array([0.5], np.float32))
    colour = model.light_colour.detach().numpy()
    levels = list(ev.CONSISTENCY_LEVELS)
    relit = [relight(a[0], s[0], colour, k, clip=False) for k in levels]
    got = ev.scene_consistency([a[0]] * 3, [s[0]] * 3, colour, relit, levels)
    assert got["share_monotone"] == 1.0 and got["rho_disagreement"] == pytest.approx(0.0)


def test_eval_refuses_nan_sequence_frames_before_writing(data, tmp_path):
    from lightning_pipe.frames import frame_writer

    d, seq = data
    model = CLIDNet(ModelConfig(**TINY["model"]))
    save_checkpoint(tmp_path / "m.pt", model, {"image_size": [H, W]})
    images = [np.full((H, W, 3), 0.3, np.float32) for _ in range(5)]
    images[3][2, 2, 1] = np.nan
    with frame_writer(tmp_path / "nan.parquet", H, W, {"capture_level": 0.5}) as writer:
        for i, img in enumerate(images):
            writer.append(frame_index=i, timestamp_ns=i, level=0.5, tx=0.0, ty=0.0, tz=0.0,
                          qx=0.0, qy=0.0, qz=0.0, qw=1.0, image=img)
    out = tmp_path / "tables"
    spec = f"s={tmp_path / 'nan.parquet'},{seq['ref000']},{seq['ref100']}"
    code = main(["relight-eval", "--model", str(tmp_path / "m.pt"), "--static",
                 str(d / "static.parquet"), "--sequences", spec, "--out-dir", str(out),
                 "--figure", str(tmp_path / "f.png"), "--params", json.dumps(TINY)])
    assert code == 2 and not out.exists() and not (tmp_path / "f.png").exists()


def _table_i(psnr: float, pairs: int = 50) -> pd.DataFrame:
    """A Table I as summarise_fidelity writes it: CLID, then the reference methods."""
    rows = []
    for method, offset in (("CLID", 0.0), ("naive (level ratio)", -5.0),
                           ("ground truth A + k·S", 15.0)):
        for transition, n in (("All", 2 * pairs), ("50→0", pairs), ("25→50", pairs)):
            rows.append({"method": method, "transition": transition, "pairs": n,
                         "psnr_db": psnr + offset, "psnr_db_std": 1.0, "ssim": 0.9,
                         "ssim_std": 0.01, "dlum_pct": 10.0, "psnr_db_vs_noise_free": psnr + 1,
                         "ssim_vs_noise_free": 0.95})
    return pd.DataFrame(rows)


def test_compare_models_puts_each_configuration_side_by_side():
    table = ev.compare_models({"default": _table_i(26.0), "paper_literal": _table_i(24.0)})
    assert list(dict.fromkeys(table["model"])) == ["default", "paper_literal", "(reference)"]
    clid = table[table["method"] == "CLID"].set_index(["model", "transition"])
    assert clid.loc[("default", "All"), "psnr_db"] == 26.0
    assert clid.loc[("paper_literal", "50→0"), "psnr_db"] == 24.0
    refs = table[table["model"] == "(reference)"]
    assert set(refs["method"]) == {"naive (level ratio)", "ground truth A + k·S"}
    assert len(refs) == 6  # the first table's, once


def test_compare_models_refuses_tables_of_other_stills():
    with pytest.raises(ev.ComparisonError, match="'other'.*not the same stills"):
        ev.compare_models({"default": _table_i(26.0), "other": _table_i(26.0, pairs=40)})
    with pytest.raises(ValueError, match="no CLID rows"):
        ev.compare_models({"default": _table_i(26.0)[lambda t: t["method"] != "CLID"]})
    with pytest.raises(ValueError, match="lacks column"):
        ev.compare_models({"default": _table_i(26.0).drop(columns="ssim")})


def test_relighting_models_command(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    _table_i(26.0).to_csv(a, index=False)
    _table_i(24.0).to_csv(b, index=False)
    stem = tmp_path / "out" / "relighting_models"
    assert main(["relighting-models", "--tables", f"default={a}", f"paper_literal={b}",
                 "--out", str(stem)]) == 0
    table = pd.read_csv(stem.with_suffix(".csv"))
    assert list(dict.fromkeys(table["model"])) == ["default", "paper_literal", "(reference)"]
    assert stem.with_suffix(".md").read_text().startswith("**Table I for each CLID")
    # a truncated table: one line naming the file, nothing written
    bad = tmp_path / "bad.csv"
    bad.write_bytes(a.read_bytes()[:40])
    out2 = tmp_path / "out2" / "t"
    assert main(["relighting-models", "--tables", f"default={a}", f"x={bad}",
                 "--out", str(out2)]) == 2
    assert str(bad) in capsys.readouterr().err
    assert not out2.parent.exists()
    assert main(["relighting-models", "--tables", f"default={a}", f"default={b}",
                 "--out", str(out2)]) == 2
    assert main(["relighting-models", "--tables", str(a), "--out", str(out2)]) == 2
