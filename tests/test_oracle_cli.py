"""The oracle commands end to end on a tiny sequence, and their refusals of bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fixtures.scores import write_synthetic_decomposition

from lightning_pipe.cli import main
from lightning_pipe.oracle.dp import schedule_energy
from lightning_pipe.oracle.energy import PowerModel, Weights, energy_terms
from lightning_pipe.oracle.solve import read_calibration
from lightning_pipe.schedules import read_schedule
from lightning_pipe.scores.cache import ScoreChunk, read_scores, write_scores

LEVELS = [0.0, 0.5, 1.0]
SCORES = {"levels": LEVELS, "scorer": {"cell": 8},
          "matcher": {"nfeatures": 150, "nlevels": 3, "patch_size": 15}}
WEIGHTS = {"lambda_D": 1.0, "lambda_P": 0.5, "lambda_M": 1.0, "lambda_S": 0.2}
# no sweep or reference-level runs here: the linear calibration without the relit check
LINEAR = json.dumps({"calibration": {"tracking_risk": {"weight": 0},
                                     "relit_trust": {"enabled": False}}})
NO_TRUST = json.dumps({"calibration": {"relit_trust": {"enabled": False}}})


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    d = tmp_path_factory.mktemp("oracle")
    relit = write_synthetic_decomposition(d / "relit.parquet", frames=6, height=72, width=96,
                                          ambient=0.01, light_gain=2.0)
    assert main(["scores", "--decomposition", str(relit), "--out", str(d / "scores.npz"),
                 "--params", json.dumps(SCORES), "--no-progress"]) == 0
    (d / "weights.json").write_text(json.dumps(WEIGHTS))
    assert main(["oracle-calibrate", "--sequence", f"seq={d / 'scores.npz'}",
                 "--out", str(d / "calibration.json"), "--params", LINEAR]) == 0
    return d, relit


def _oracle(d, relit, out, *extra):
    return main(["oracle", "--scores", str(d / "scores.npz"), "--decomposition", str(relit),
                 "--out", str(out), "--calibration", str(d / "calibration.json"),
                 "--params", json.dumps({"levels": LEVELS}), *extra])


def test_oracle_writes_the_optimal_schedule_with_its_terms(seq, tmp_path):
    d, relit = seq
    out = tmp_path / "oracle.parquet"
    assert _oracle(d, relit, out, "--weights", str(d / "weights.json")) == 0
    s = read_schedule(out, LEVELS)
    assert s.name == "oracle" and len(s) == 6
    assert s.frame_index.tolist() == list(range(6))
    assert s.timestamp_ns.tolist() == [t * 100_000_000 for t in range(6)]
    assert set(s.terms) == {"D", "P", "unary", "match_next", "smooth_next"}
    w = s.parameters["weights"]
    assert w == WEIGHTS
    total = (s.terms["unary"].sum()
             + np.nansum(w["lambda_M"] * (1 - s.terms["match_next"]) + w["lambda_S"] * s.terms["smooth_next"]))
    assert total == pytest.approx(s.parameters["energy"])
    assert np.isnan(s.terms["match_next"][-1])
    assert s.parameters["energy"] <= min(s.parameters["constant_energies"].values()) + 1e-9
    cache = read_scores(d / "scores.npz")
    d_unit, m_unit = read_calibration(d / "calibration.json").penalties(cache.D, cache.M)
    assert d_unit.min() >= 0 and d_unit.max() <= 1 and m_unit.min() >= 0 and m_unit.max() <= 1
    unary, pairwise = energy_terms(d_unit, m_unit, np.array(LEVELS), Weights(**WEIGHTS),
                                   PowerModel())
    assert schedule_energy(s.level_index, unary, pairwise) == pytest.approx(s.parameters["energy"])
    # weights given as params work the same
    out2 = tmp_path / "oracle2.parquet"
    assert main(["oracle", "--scores", str(d / "scores.npz"), "--decomposition", str(relit),
                 "--out", str(out2), "--calibration", str(d / "calibration.json"), "--params",
                 json.dumps({"levels": LEVELS, "weights": WEIGHTS})]) == 0
    assert np.array_equal(read_schedule(out2).level_index, s.level_index)


def test_power_weight_drives_the_light_down(seq, tmp_path):
    d, relit = seq
    cheap = tmp_path / "cheap.json"
    cheap.write_text(json.dumps({**WEIGHTS, "lambda_P": 100.0}))
    assert _oracle(d, relit, tmp_path / "o.parquet", "--weights", str(cheap)) == 0
    assert read_schedule(tmp_path / "o.parquet").level_index.tolist() == [0] * 6


def test_oracle_refuses_bad_input_before_writing(seq, tmp_path, capsys):
    d, relit = seq
    out = tmp_path / "o.parquet"
    assert _oracle(d, relit, out) == 2
    assert "oracle.weights" in capsys.readouterr().err
    neg = tmp_path / "neg.json"
    neg.write_text(json.dumps({**WEIGHTS, "lambda_S": -1}))
    assert _oracle(d, relit, out, "--weights", str(neg)) == 2
    assert "lambda_S" in capsys.readouterr().err
    # a cache for another sequence length
    other = write_synthetic_decomposition(tmp_path / "other.parquet", frames=5, height=72,
                                          width=96)
    assert _oracle(d, other, out, "--weights", str(d / "weights.json")) == 2
    assert "holds 6 frames, the sequence has 5" in capsys.readouterr().err
    # NaN scores
    good = read_scores(d / "scores.npz")
    m = good.M.copy()
    m[1, 0, 2] = np.nan
    write_scores(tmp_path / "nan.npz", ScoreChunk(good.D, m, good.levels, 0, 6, good.meta))
    assert main(["oracle", "--scores", str(tmp_path / "nan.npz"), "--decomposition", str(relit),
                 "--out", str(out), "--weights", str(d / "weights.json"),
                 "--calibration", str(d / "calibration.json"),
                 "--params", json.dumps({"levels": LEVELS})]) == 2
    assert "non-finite" in capsys.readouterr().err
    # other levels than the cache's
    assert main(["oracle", "--scores", str(d / "scores.npz"), "--decomposition", str(relit),
                 "--out", str(out), "--weights", str(d / "weights.json"),
                 "--calibration", str(d / "calibration.json")]) == 2
    assert "levels" in capsys.readouterr().err
    assert not out.exists()


def test_schedule_commands_and_figure(seq, tmp_path):
    d, relit = seq
    params = json.dumps({"levels": LEVELS, "feedback": {"period_frames": 2}})
    assert main(["schedule-constant", "--decomposition", str(relit), "--name", "const050",
                 "--out", str(tmp_path / "c.parquet"), "--params", params]) == 0
    c = read_schedule(tmp_path / "c.parquet", LEVELS)
    assert c.name == "const050" and c.level.tolist() == [0.5] * 6
    assert main(["schedule-constant", "--decomposition", str(relit), "--level", "0.3",
                 "--out", str(tmp_path / "x.parquet"), "--params", params]) == 2
    assert main(["schedule-feedback", "--decomposition", str(relit),
                 "--out", str(tmp_path / "f.parquet"), "--params", params]) == 0
    f = read_schedule(tmp_path / "f.parquet", LEVELS)
    assert f.name == "feedback" and f.parameters["period_frames"] == 2
    assert f.level_index[0] == 1  # starts at the initial level (0.5)
    assert main(["oracle", "--scores", str(d / "scores.npz"), "--decomposition", str(relit),
                 "--out", str(tmp_path / "o.parquet"), "--weights", str(d / "weights.json"),
                 "--calibration", str(d / "calibration.json"), "--params", params]) == 0
    png = tmp_path / "fig" / "oracle_seq.png"
    assert main(["schedule-figure", "--schedule", str(tmp_path / "o.parquet"),
                 "--compare", str(tmp_path / "f.parquet"), "--decomposition", str(relit),
                 "--out", str(png), "--title", "seq",
                 "--params", json.dumps({"levels": LEVELS, "figure": {"insets": 3}})]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    other = write_synthetic_decomposition(tmp_path / "other.parquet", frames=5, height=72,
                                          width=96)
    assert main(["schedule-figure", "--schedule", str(tmp_path / "o.parquet"),
                 "--decomposition", str(other), "--out", str(tmp_path / "bad.png"),
                 "--params", params]) == 2
    assert not (tmp_path / "bad.png").exists()


def test_degenerate_terms_are_refused_naming_sequence_and_term(seq, tmp_path, capsys):
    d, relit = seq
    good = read_scores(d / "scores.npz")
    write_scores(tmp_path / "dead.npz", ScoreChunk(good.D, np.zeros_like(good.M), good.levels,
                                                   0, 6, good.meta))
    out = tmp_path / "cal.json"
    assert main(["oracle-calibrate", "--sequence", f"deadseq={tmp_path / 'dead.npz'}",
                 "--out", str(out), "--params", LINEAR]) == 2
    err = capsys.readouterr().err
    assert "deadseq" in err and "matching" in err and "degenerate" in err
    assert not out.exists()
    # a sequence whose own M is all zero under a good calibration: refused, not all-zero
    assert main(["oracle", "--scores", str(tmp_path / "dead.npz"), "--decomposition",
                 str(relit), "--out", str(tmp_path / "o.parquet"), "--weights",
                 str(d / "weights.json"), "--calibration", str(d / "calibration.json"),
                 "--sequence", "deadseq", "--params", json.dumps({"levels": LEVELS})]) == 2
    err = capsys.readouterr().err
    assert "deadseq" in err and "term M" in err
    assert not (tmp_path / "o.parquet").exists()


def _sweep_run(root, level, states, cond="const", r=0):
    run = root / f"{cond}{round(level * 100):03d}" / f"run{r}"
    run.mkdir(parents=True)
    rows = [f"{i},{1 + 0.1 * i:.1f},{s},10" for i, s in enumerate(states)]
    (run / "states.csv").write_text("frame_index,timestamp_s,state,tracked_points\n"
                                    + "\n".join(rows) + "\n")
    return ["--sweep-run", "seq", f"{level}", str(run)]


def test_calibration_fits_the_tracking_risk_on_the_sweep_runs(seq, tmp_path, capsys):
    """The default weight needs the sweep; the curve lands in the file, and the oracle's
    calibrated M is the linear one minus weight × risk."""
    d, _ = seq
    runs = [*_sweep_run(tmp_path, 0.0, ["LOST"] * 6), *_sweep_run(tmp_path, 0.5, ["OK"] * 6),
            *_sweep_run(tmp_path, 1.0, ["OK", "OK", "OK", "LOST", "OK", "OK"])]
    out = tmp_path / "cal.json"
    base = ["oracle-calibrate", "--sequence", f"seq={d / 'scores.npz'}", "--out", str(out),
            "--params", NO_TRUST, "--min-run", "2"]
    assert main(base) == 2  # the default weight (> 0) without sweep runs
    err = capsys.readouterr().err
    assert "oracle.calibration.tracking_risk.weight" in err and "seq" in err
    assert not out.exists()
    assert main([*base, *runs]) == 0
    risky = read_calibration(out)
    assert risky.risk_weight == 3.0 and risky.tracking is not None
    assert json.loads(out.read_text())["tracking_risk"]["weight"] == 3.0
    linear = read_calibration(d / "calibration.json")
    cache = read_scores(d / "scores.npz")
    _, m_linear = linear.penalties(cache.D, cache.M)
    _, m_risky = risky.penalties(cache.D, cache.M)
    np.testing.assert_allclose(m_linear - m_risky, 3.0 * risky.tracking.risk(cache.M))
    assert risky.tracking.tracked[-1] > 0 and sum(risky.tracking.samples) == 3 * 5
    # these 6-frame runs hold no stretch of the evaluation's 10 OK frames: nothing tracked
    assert main([*base[:-2], *runs]) == 2
    assert "never tracked a frame" in capsys.readouterr().err
    assert main([*base[:-1], "0", *runs]) == 2
    assert "'--min-run': must be at least 1" in capsys.readouterr().err


@pytest.mark.parametrize(("spec", "needle"), [
    (["--sweep-run", "other", "0.5", "RUN"], "'--sweep-run': sequence 'other'"),
    (["--sweep-run", "seq", "half", "RUN"], "'--sweep-run': level must be a number"),
    (["--sweep-run", "seq", "0.25", "RUN"], "sweep level 0.25 is not one of"),
    (["--sweep-run", "seq", "0.5", "MISSING"], "states.csv: sweep run has no states file"),
])
def test_bad_sweep_runs_are_refused_naming_them(seq, tmp_path, capsys, spec, needle):
    d, _ = seq
    run = tmp_path / "run"
    run.mkdir()
    (run / "states.csv").write_text("frame_index,timestamp_s,state,tracked_points\n0,1.0,OK,9\n")
    spec = [str(run) if a == "RUN" else str(tmp_path / "gone") if a == "MISSING" else a
            for a in spec]
    out = tmp_path / "cal.json"
    assert main(["oracle-calibrate", "--sequence", f"seq={d / 'scores.npz'}", "--out",
                 str(out), *spec, "--params", NO_TRUST]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()


def test_energy_terms_table(seq, tmp_path):
    d, relit = seq
    assert _oracle(d, relit, tmp_path / "o.parquet", "--weights", str(d / "weights.json")) == 0
    stem = tmp_path / "energy" / "energy_terms"
    assert main(["energy-terms", "--sequence", f"seq={d / 'scores.npz'},{tmp_path / 'o.parquet'}",
                 "--roles", "seq=train", "--calibration", str(d / "calibration.json"),
                 "--out-stem", str(stem), "--params", json.dumps({"levels": LEVELS})]) == 0
    import pandas as pd

    table = pd.read_csv(f"{stem}.csv")
    assert table["sequence"].tolist() == ["seq"]
    for term in ("D swing", "M swing", "P swing"):
        assert 0.0 <= table[term][0] <= 1.0
    assert table["P swing"][0] == pytest.approx(21.3636 / (21.3636 + 9.5455))
    assert all(stem.with_suffix(ext).is_file() for ext in (".md", ".tex"))


def test_bins_that_do_not_increase_are_refused_naming_the_key(seq, tmp_path, capsys):
    d, _ = seq
    out = tmp_path / "cal.json"
    params = json.dumps({"calibration": {"tracking_risk": {"bins": [0.0, 0.05, 0.02, 1.0]},
                                         "relit_trust": {"enabled": False}}})
    assert main(["oracle-calibrate", "--sequence", f"seq={d / 'scores.npz'}", "--out", str(out),
                 *_sweep_run(tmp_path, 0.5, ["OK"] * 6), "--params", params]) == 2
    assert "oracle.calibration.tracking_risk.bins" in capsys.readouterr().err
    assert not out.exists()


def _trust_runs(root, level, relit, recorded):
    """--trust-run words: one relit and one recorded run of the sequence at ``level``."""
    words = []
    for source, cond, states in (("relit", "const", relit), ("recorded", "real", recorded)):
        run = _sweep_run(root, level, states, cond)[-1]
        words += ["--trust-run", "seq", f"{level}", source, run]
    return words


def test_a_reference_level_whose_relit_frames_track_where_the_recording_does_not_is_left_out(
        seq, tmp_path, capsys):
    """Relit 0 % tracks 3 of 6 frames that the 0 % recording loses: 0 % is untrusted, and the
    oracle, even with power far dearer than anything else, never picks it. The same runs
    within tolerance leave every level in. Missing runs are refused naming the key."""
    d, relit = seq
    out = tmp_path / "cal.json"
    params = json.dumps({"calibration": {"tracking_risk": {"weight": 0}}})
    base = ["oracle-calibrate", "--sequence", f"seq={d / 'scores.npz'}", "--out", str(out),
            "--min-run", "3", "--params", params]   # 6-frame runs: stretches of 3 count
    assert main(base) == 2
    err = capsys.readouterr().err
    assert "oracle.calibration.relit_trust.enabled" in err and "seq" in err
    assert not out.exists()
    ok, lost = ["OK"] * 6, ["LOST"] * 3 + ["OK"] * 3
    assert main([*base, *_trust_runs(tmp_path / "a", 0.0, ok, lost),
                 *_trust_runs(tmp_path / "a", 1.0, ok, ok)]) == 0
    cal = read_calibration(out)
    assert cal.untrusted == (0.0,) and cal.trust_tolerance == 0.05
    assert {(c.level, c.optimistic_share) for c in cal.trust_checks} == {(0.0, 0.5), (1.0, 0.0)}
    cheap = tmp_path / "w.json"
    cheap.write_text(json.dumps({**WEIGHTS, "lambda_P": 50.0}))
    assert _oracle_with(d, relit, tmp_path / "o.parquet", out, "--weights", str(cheap)) == 0
    assert read_schedule(tmp_path / "o.parquet", LEVELS).level_index.min() == 1
    stem = tmp_path / "energy" / "energy_terms"
    assert main(["energy-terms", "--sequence", f"seq={d / 'scores.npz'},{tmp_path / 'o.parquet'}",
                 "--calibration", str(out), "--out-stem", str(stem),
                 "--params", json.dumps({"levels": LEVELS})]) == 0
    caption = stem.with_suffix(".md").read_text()
    assert "0 %: 0.50 (seq)" in caption and "tolerance 0.05): 0 %." in caption
    lenient = json.dumps({"calibration": {"tracking_risk": {"weight": 0},
                                          "relit_trust": {"tolerance": 0.5}}})
    assert main([*base[:-1], lenient, *_trust_runs(tmp_path / "b", 0.0, ok, lost)]) == 0
    assert read_calibration(out).untrusted == ()
    assert _oracle_with(d, relit, tmp_path / "o2.parquet", out, "--weights", str(cheap)) == 0
    assert read_schedule(tmp_path / "o2.parquet", LEVELS).level_index.min() == 0


@pytest.mark.parametrize(("spec", "needle"), [
    (["--trust-run", "other", "0", "relit", "RUN"], "'--trust-run': sequence 'other'"),
    (["--trust-run", "seq", "none", "relit", "RUN"], "'--trust-run': level must be a number"),
    (["--trust-run", "seq", "0", "rendered", "RUN"], "source must be relit or recorded"),
    (["--trust-run", "seq", "0", "relit", "MISSING"], "reference-level run has no states"),
    (["--trust-run", "seq", "0", "relit", "RUN"], "seq at level 0 has no recorded runs"),
])
def test_bad_trust_runs_are_refused_naming_them(seq, tmp_path, capsys, spec, needle):
    d, _ = seq
    run = _sweep_run(tmp_path, 0.0, ["OK"] * 6)[-1]
    spec = [run if a == "RUN" else str(tmp_path / "gone") if a == "MISSING" else a
            for a in spec]
    out = tmp_path / "cal.json"
    assert main(["oracle-calibrate", "--sequence", f"seq={d / 'scores.npz'}", "--out",
                 str(out), *spec, "--params",
                 json.dumps({"calibration": {"tracking_risk": {"weight": 0}}})]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()


def _oracle_with(d, relit, out, calibration, *extra):
    return main(["oracle", "--scores", str(d / "scores.npz"), "--decomposition", str(relit),
                 "--out", str(out), "--calibration", str(calibration),
                 "--params", json.dumps({"levels": LEVELS}), *extra])
