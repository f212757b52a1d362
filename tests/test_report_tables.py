"""The SLAM tables: medians with spreads, lost tracks shown as ∞, verdict columns."""

import math

import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import mannwhitneyu

from lightning_pipe.evaluation.aggregate import spread, write_condition
from lightning_pipe.report import slam_tables
from lightning_pipe.tables import write_table


def _cond(c_values, wrmse_values, light=0.5):
    return {"summary": {"C": spread(c_values), "WRMSE": spread(wrmse_values),
                        "ATE": spread([w * c * c for w, c in zip(wrmse_values, c_values, strict=True)]),
                        "length_ratio": spread(c_values)},
            "light_mean_percent": 100 * light, "power_w": 21.3636 * light + 9.5455,
            "runs": [{"WRMSE": None if math.isinf(w) else w} for w in wrmse_values],
            "runs_failed": 0}


def test_cell_shows_median_and_spread_and_infinity():
    assert slam_tables._cell(_cond([0.5, 0.7, 0.9], [1, 2, 3]), "C", 2) == "0.70 [0.50–0.90]"
    assert slam_tables._cell(_cond([0.0], [math.inf]), "WRMSE", 3) == "∞"
    assert slam_tables._cell(None, "C", 2) == "–"


def test_a_metric_some_runs_leave_undefined_says_over_how_many_runs():
    """ATE of a run with no usable trajectory is undefined (C 0, WRMSE ∞ in the same row):
    the cell's median is over the other runs, and says so."""
    cond = {"summary": {"ATE": spread([0.04, None, None]), "C": spread([0.9, 0.0, 0.0])}}
    assert slam_tables._cell(cond, "ATE", 3) == "0.040 (1/3)"
    assert slam_tables._cell(cond, "C", 2) == "0.00 [0.00–0.90]"
    cond = {"summary": {"ATE": spread([0.04, 0.06, None])}}
    assert slam_tables._cell(cond, "ATE", 3) == "0.050 [0.040–0.060] (2/3)"
    assert slam_tables._cell({"summary": {"ATE": spread([None, None])}}, "ATE", 3) == "n/a"


def test_oracle_table_verdict():
    conds = {"s": {"const000": _cond([0.5], [2.0], 0.0), "const100": _cond([0.6], [1.0], 1.0),
                   "oracle": _cond([0.9], [0.5], 0.4)},
             "t": {"const000": _cond([0.5], [0.2], 0.0), "const100": _cond([0.6], [1.0], 1.0),
                   "oracle": _cond([0.9], [0.5], 0.4)}}
    df = slam_tables.oracle_table(conds, {"s": "train", "t": "eval"}, with_ilc=False)
    assert list(df["OIS beats both"]) == ["yes", "no"]
    assert df.loc[0, "OIS light μ (%)"] == "40"


def test_captured_table_judges_real_captures_only():
    # The relit baselines lose, the captured ones do not: the captured verdict must not
    # look at a relit condition.
    conds = {"s": {"const000": _cond([0.5], [9.0], 0.0), "const100": _cond([0.6], [9.0], 1.0),
                   "oracle": _cond([0.9], [0.5], 0.8),
                   "real000": _cond([0.4, 0.5], [3.0, 4.0], 0.0),
                   "recording": _cond([0.99, 0.99], [0.10, 0.30], 0.5),
                   "captured_oracle": _cond([0.99, 0.99], [0.20, 0.20], 0.8),
                   "real100": _cond([0.99, 0.99], [0.12, 0.14], 1.0)},
             "t": {"captured_oracle": _cond([0.9], [0.5], 0.4)}}
    df = slam_tables.captured_table(conds, {"s": "eval", "t": "train"}).set_index("Sequence")
    s = df.loc["s"]
    assert s["OIS beats both"] == "no"                 # 0.20 vs real100's 0.13
    assert s["OIS beats capture level"] == "no"        # 0.20 vs the recording's median 0.20
    assert s["OIS < 0% (run pairs)"] == "100 %" and s["OIS < 100% (run pairs)"] == "0 %"
    assert s["OIS < capture level (run pairs)"] == "50 %"
    assert s["capture level (%)"] == "50" and s["OIS light μ (%)"] == "80"
    assert s["capture level WRMSE"] == "0.200 [0.100–0.300]"
    # a sequence without reference recordings gets dashes, not a verdict
    assert df.loc["t", "OIS beats both"] == "–" and df.loc["t", "0% C"] == "–"


def test_best_fixed_level_ranks():
    conds = {"a": {"const000": _cond([1], [3.0]), "const050": _cond([1], [1.0]),
                   "const100": _cond([1], [2.0])},
             "b": {"const000": _cond([1], [math.inf]), "const050": _cond([1], [1.0]),
                   "const100": _cond([1], [0.5])}}
    df = slam_tables.best_fixed_level(conds, ["const000", "const050", "const100"])
    assert df.iloc[0]["Schedule"] == "const050" and df.iloc[0]["mean rank"] == 1.5
    assert df.set_index("Schedule").loc["const000", "best on"] == 0


def test_write_slam_tables_reads_condition_files(tmp_path):
    for name, c in (("const000", _cond([0.2], [math.inf], 0.0)), ("oracle", _cond([0.8], [0.4])),
                    ("const100", _cond([0.7], [0.9], 1.0))):
        write_condition(tmp_path / "eval" / "seq" / f"{name}.json", c)
    paths = slam_tables.write_slam_tables(tmp_path / "eval", tmp_path / "out", ["seq"],
                                          {"seq": "eval"}, ["const000", "oracle", "const100"],
                                          with_ilc=False)
    assert all(p.is_file() for p in paths)
    table = pd.read_csv(tmp_path / "out" / "oracle.csv")
    assert table.loc[0, "0% WRMSE"] == "∞" and table.loc[0, "OIS beats both"] == "yes"


def test_markdown_and_latex_cells_survive_their_special_characters(tmp_path):
    """A pipe must not split a Markdown cell; pdflatex with the paper's fonts gets ASCII."""
    from lightning_pipe.tables import _TEX, tex_escape

    df = pd.DataFrame({"Mean |k − k*|": ["a|b"], "light μ (%)": ["∞"], "OIS < 0%": ["$x^2~{}"]})
    _, md, tex = write_table(df, tmp_path / "t", caption="λ_D ≥ 0.1 · ρ")
    header, rule, row = md.read_text().splitlines()[-3:]
    cells = [line.replace("\\|", "").count("|") for line in (header, rule, row)]
    assert cells == [4, 4, 4]
    assert tex.read_text().isascii()
    everything = "".join(_TEX) + "plain text 0.5"
    assert tex_escape(everything).isascii()
    assert tex_escape("a_b & 50%") == r"a\_b \& 50\%"


def test_write_table_three_formats(tmp_path):
    df = pd.DataFrame({"name": ["a_b"], "value": [1.23456]})
    csv, md, tex = write_table(df, tmp_path / "t", caption="50% → done")
    assert "1.235" in md.read_text() and r"a\_b" in tex.read_text()
    assert r"$\rightarrow$" in tex.read_text() and pd.read_csv(csv).loc[0, "value"] == 1.23456


def test_write_table_keeps_a_dotted_stem_and_one_row_per_line(tmp_path):
    df = pd.DataFrame({"note": ["line 1\nline 2"]})
    paths = write_table(df, tmp_path / "budget.v2")
    assert [p.name for p in paths] == ["budget.v2.csv", "budget.v2.md", "budget.v2.tex"]
    assert paths[1].read_text().splitlines()[-1] == "| line 1 line 2 |"


def test_oracle_table_reports_run_pair_shares():
    conds = {"s": {"const000": _cond([0.5] * 3, [2.0, 3.0, math.inf], 0.0),
                   "const100": _cond([0.9] * 3, [0.20, 0.30, 0.40], 1.0),
                   "oracle": _cond([0.9] * 3, [0.25, 0.35, 0.45], 0.9)}}
    row = slam_tables.oracle_table(conds, {"s": "eval"}, with_ilc=False).iloc[0]
    assert row["OIS beats both"] == "no"           # medians 0.35 > 0.30
    assert row["OIS < 0% (run pairs)"] == "100 %"   # a lost run (∞) loses to every run
    assert row["OIS < 100% (run pairs)"] == "33 %"  # 3 of 9 pairs


values = st.lists(st.floats(0.0, 10.0) | st.just(math.inf), min_size=1, max_size=6)


@given(values, values)
def test_share_better_is_complementary(a, b):
    assert slam_tables.share_better(a, b) + slam_tables.share_better(b, a) == pytest.approx(1.0)


@given(values)
def test_share_better_against_itself_is_a_coin_flip(a):
    assert slam_tables.share_better(a, a) == pytest.approx(0.5)


def test_share_better_extremes_and_empty():
    assert slam_tables.share_better([0.1, 0.2], [0.3, math.inf]) == 1.0
    assert slam_tables.share_better([math.inf], [0.3]) == 0.0
    with pytest.raises(ValueError):
        slam_tables.share_better([], [1.0])



def test_best_fixed_level_ties_share_their_rank_and_a_lost_sequence_has_no_best():
    """Levels that all lost the map (WRMSE ∞) are equally bad: no name decides between them."""
    lost = {"const000": _cond([0], [math.inf]), "const050": _cond([0], [math.inf]),
            "const100": _cond([0], [math.inf])}
    one = {"const000": _cond([0], [math.inf]), "const050": _cond([1], [1.0]),
           "const100": _cond([0], [math.inf])}
    df = slam_tables.best_fixed_level({"s1": lost, "s2": one},
                                      ["const000", "const050", "const100"]).set_index("Schedule")
    assert df.loc["const000", "mean rank"] == df.loc["const100", "mean rank"] == 2.25
    assert df.loc["const050", "mean rank"] == 1.5
    assert df["best on"].to_dict() == {"const050": 1, "const000": 0, "const100": 0}

def _online(c_values, light):
    cond = _cond(c_values, [1.0] * len(c_values), light)
    cond["runs"] = [{"C": c, "WRMSE": 1.0} for c in c_values]
    return cond


def test_online_table_verdict_and_run_pairs_on_completion():
    conds = {"tie": {"fixed000": _online([0.50, 0.55], 0.0),
                     "ilc": _online([0.986, 0.9885, 0.995], 0.95),
                     "fixed100": _online([0.987, 0.989, 0.997], 1.0)},
             "win": {"fixed000": _online([0.0, 0.0], 0.0),
                     "ilc": _online([0.9, 0.95], 0.6),
                     "fixed100": _online([0.5, 0.6], 1.0)}}
    df = slam_tables.online_table(conds).set_index("Run")
    assert df.loc["tie", "ILC tracks further than both"] == "no"   # median 0.9885 < 0.989
    assert df.loc["tie", "ILC C > 0% (run pairs)"] == "100 %"
    assert df.loc["tie", "ILC C > 100% (run pairs)"] == "33 %"      # 3 of 9 pairs
    assert df.loc["win", "ILC tracks further than both"] == "yes"
    assert df.loc["win", "ILC C > 100% (run pairs)"] == "100 %"
    assert slam_tables.run_completion({"runs": [{"C": None}, {"C": 0.5}]}) == [0.0, 0.5]



def test_online_table_without_a_baseline_gives_no_verdict(tmp_path):
    conds = {"partial": {"fixed000": _online([0.5, 0.6], 0.0), "ilc": _online([0.9], 0.6)}}
    df = slam_tables.online_table(conds)
    assert df.loc[0, "ILC tracks further than both"] == "–"
    write_table(df, tmp_path / "online", "partial")   # writes (a NaN cell broke the writer)
    assert "–" in (tmp_path / "online.md").read_text()

def test_permutation_p_value_exact_extremes():
    # 5 runs a side, every candidate run below every baseline run: 1 split of C(10, 5) = 252
    assert slam_tables.permutation_p_value([0.1] * 5, [0.2] * 5) == pytest.approx(1 / 252)
    assert slam_tables.permutation_p_value([0.1, 0.2, 0.3, 0.4, math.inf],
                                           [0.5, 0.6, 0.7, 0.8, 0.9]) > 0.004  # a lost run
    # one run a side: a difference can never be shown
    assert slam_tables.permutation_p_value([0.1], [0.2]) == pytest.approx(0.5)
    assert slam_tables.permutation_p_value([0.3], [0.2]) == pytest.approx(1.0)
    # identical conditions: every split scores the same
    assert slam_tables.permutation_p_value([0.2, 0.2], [0.2, 0.2]) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        slam_tables.permutation_p_value([], [1.0])


distinct = st.lists(st.integers(0, 10_000), min_size=2, max_size=12, unique=True)


@settings(max_examples=60, deadline=None)
@given(distinct, st.integers(1, 6))
def test_permutation_p_value_is_the_exact_mann_whitney_test(pooled, n):
    """Without ties the test is the exact one-sided Mann–Whitney U test (scipy's)."""
    n = min(n, len(pooled) - 1)
    candidate, baseline = [float(v) for v in pooled[:n]], [float(v) for v in pooled[n:]]
    expected = mannwhitneyu(candidate, baseline, alternative="less", method="exact").pvalue
    assert slam_tables.permutation_p_value(candidate, baseline) == pytest.approx(expected)


def test_permutation_p_value_samples_large_pools(monkeypatch):
    candidate = [0.1, 0.15, 0.2, 0.3, 0.35, 0.5, 0.55]
    baseline = [0.25, 0.4, 0.45, 0.6, 0.65, 0.7, 0.75]
    exact = slam_tables.permutation_p_value(candidate, baseline)        # C(14, 7) = 3432
    monkeypatch.setattr(slam_tables, "EXACT_SPLITS", 3000)
    sampled = slam_tables.permutation_p_value(candidate, baseline)
    assert sampled == pytest.approx(exact, abs=0.02)
    assert sampled == slam_tables.permutation_p_value(candidate, baseline)  # seeded
    # the sampled test counts the observed split: fully separated runs never give p = 0
    # (10 a side: C(20, 10) = 184 756 splits, so 3000 draws almost never hold the observed)
    separated = slam_tables.permutation_p_value([0.1] * 10, [0.9] * 10)
    assert 1 / 3001 <= separated < 0.002   # exact: 1 / 184 756


def test_significant_verdicts_need_the_repeats():
    five = {"const000": _cond([0.5] * 5, [2.0, 2.1, 2.2, 2.3, 2.4], 0.0),
            "const100": _cond([0.9] * 5, [0.30, 0.31, 0.32, 0.33, 0.34], 1.0),
            "oracle": _cond([0.9] * 5, [0.20, 0.21, 0.22, 0.23, 0.24], 0.6)}
    one = {name: _cond([c["summary"]["C"]["median"]], [c["runs"][0]["WRMSE"]])
           for name, c in five.items()}
    overlap = dict(five, oracle=_cond([0.9] * 5, [0.20, 0.29, 0.31, 0.335, 0.36], 0.6))
    df = slam_tables.oracle_table({"five": five, "one": one, "overlap": overlap},
                                  {}, with_ilc=False).set_index("Sequence")
    assert list(df["OIS beats both"]) == ["yes", "yes", "yes"]
    # one run a side can show no p < 0.05 at all: not measured, rather than "no"
    assert list(df["OIS beats both (p < 0.05)"]) == ["yes", "n/a", "no"]
    three = {"const000": _cond([0.9] * 3, [5.0, 6.0, 7.0]),
             "const100": _cond([0.9] * 3, [8.0, 9.0, 10.0]),
             "oracle": _cond([0.9] * 3, [0.10, 0.11, 0.12])}
    separated = slam_tables.oracle_table({"three": three}, {}, with_ilc=False)
    assert separated.loc[0, "OIS beats both (p < 0.05)"] == "n/a"  # 1/C(6,3) = 0.05 at best
    missing = slam_tables.oracle_table({"m": {"oracle": five["oracle"]}}, {}, with_ilc=False)
    assert missing.loc[0, "OIS beats both (p < 0.05)"] == "–"


def test_online_significant_verdict_is_on_completion():
    conds = {"win": {"fixed000": _online([0.0] * 5, 0.0),
                     "ilc": _online([0.90, 0.91, 0.92, 0.93, 0.94], 0.6),
                     "fixed100": _online([0.50, 0.51, 0.52, 0.53, 0.54], 1.0)},
             "tie": {"fixed000": _online([0.0] * 5, 0.0),
                     "ilc": _online([0.98, 0.99, 0.99, 0.99, 1.00], 0.8),
                     "fixed100": _online([0.98, 0.99, 0.99, 0.99, 1.00], 1.0)}}
    df = slam_tables.online_table(conds).set_index("Run")
    assert df.loc["win", "ILC tracks further than both (p < 0.05)"] == "yes"
    assert df.loc["tie", "ILC tracks further than both (p < 0.05)"] == "no"
