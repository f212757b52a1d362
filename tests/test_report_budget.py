"""The time budget summed from Snakemake benchmark files (synthetic files in its formats)."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from lightning_pipe.cli import main
from lightning_pipe.errors import InputError
from lightning_pipe.report.budget import budget_table, collect, read_benchmark

HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time"
EXTENDED = HEADER + "\tjobid\trule_name\twildcards\tparams\tthreads\tcpu_usage\tresources\tinput_size_mb"


def row(s: float, rss: float | str, cpu: float | str) -> str:
    return f"{s:.2f}\t0:00:{int(s):02d}\t{rss}\t900.00\t80.00\t90.00\t1.00\t0.50\t50.00\t{cpu}"


def write(path, *lines: str, header: str = HEADER) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join([header, *lines]) + "\n")


@pytest.fixture
def bench(tmp_path):
    root = tmp_path / "benchmarks"
    write(root / "slam/seqA/const000/run0.tsv", row(9.0, 200.0, 4.0))
    write(root / "slam/seqA/const000/run1.tsv", row(11.0, 250.5, 5.0))
    write(root / "slam/vocabulary.tsv", row(2.0, "NA", "NA"))  # too short to sample
    write(root / "clid/pretrain.tsv", row(30.0, 400.0, 55.0), row(34.0, 420.0, 60.0))  # repeat()
    ext = row(3.0, 120.0, 2.5) + "\t7\tscores\tseq=seqA,chunk=0\t-\t1\t80.0\t{}\t12.5"
    write(root / "scores/seqA/chunk0.tsv", ext, header=EXTENDED)
    return root


def test_budget_sums_by_stage(bench):
    table = budget_table(collect(bench))
    by = table.set_index("stage")
    assert table["stage"].tolist() == ["clid", "slam", "scores", "TOTAL"]  # most wall first
    assert by.loc["slam", "jobs"] == 3 and by.loc["slam", "runs"] == 3
    assert by.loc["slam", "wall_s"] == pytest.approx(22.0)
    assert by.loc["slam", "cpu_s"] == pytest.approx(9.0)  # NA is missing, not zero
    assert by.loc["slam", "cpu_per_wall"] == pytest.approx(9.0 / 20.0)  # over the timed runs
    assert by.loc["slam", "peak_rss_MB"] == pytest.approx(250.5)
    assert by.loc["clid", "jobs"] == 1 and by.loc["clid", "runs"] == 2
    assert by.loc["clid", "wall_s"] == pytest.approx(64.0)
    assert by.loc["clid", "mean_wall_s"] == pytest.approx(32.0)
    assert by.loc["clid", "cpu_per_wall"] == pytest.approx(115 / 64)
    assert by.loc["TOTAL", "wall_s"] == pytest.approx(89.0)
    assert by.loc["TOTAL", "jobs"] == 5 and by.loc["TOTAL", "runs"] == 6
    assert by.loc["TOTAL", "peak_rss_MB"] == pytest.approx(420.0)
    assert table["wall_share"].iloc[:-1].sum() == pytest.approx(1.0)


def test_depth_splits_a_stage(bench):
    table = budget_table(collect(bench, depth=2)).set_index("stage")
    assert table.loc["slam/seqA", "wall_s"] == pytest.approx(20.0)
    assert table.loc["slam", "wall_s"] == pytest.approx(2.0)  # a file directly in slam/
    assert math.isnan(table.loc["slam", "cpu_s"])


def test_cli_writes_csv_md_tex(bench, tmp_path):
    stem = tmp_path / "tables" / "time_budget"
    assert main(["budget", "--benchmarks", str(bench), "--out", str(stem)]) == 0
    csv = pd.read_csv(stem.with_suffix(".csv"))
    assert csv["stage"].iloc[-1] == "TOTAL" and csv["wall_s"].iloc[-1] == pytest.approx(89.0)
    md = stem.with_suffix(".md").read_text()
    assert "| slam | 3 | 3 | 22.00 |" in md
    assert stem.with_suffix(".tex").read_text().startswith(r"\begin{table}")


@pytest.mark.parametrize(("text", "match"), [
    ("", "empty"),
    ("a\tb\n1\t2\n", "not a Snakemake benchmark file"),
    (HEADER + "\n", "no rows"),
    (HEADER + "\n" + row(1.0, 10.0, 1.0) + "\textra\n", "fields"),
    (HEADER + "\n" + row(1.0, "lots", 1.0) + "\n", "max_rss"),
    (HEADER + "\n" + "NA\t-\t1\t1\t1\t1\t1\t1\t1\t1\n", "wall seconds"),
    (HEADER + "\n" + row(1.0, 10.0, -3.0) + "\n", "cpu_time"),
])
def test_bad_benchmark_file_names_the_file(tmp_path, text, match):
    root = tmp_path / "b"
    bad = root / "slam" / "bad.tsv"
    bad.parent.mkdir(parents=True)
    bad.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        read_benchmark(bad, root)
    assert "bad.tsv" in str(info.value)


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    root = tmp_path / "b"
    write(root / "sim" / "ok.tsv", row(1.0, 10.0, 1.0))
    (root / "sim" / "broken.tsv").write_text("garbage\n")
    stem = tmp_path / "out" / "time_budget"
    assert main(["budget", "--benchmarks", str(root), "--out", str(stem)]) == 2
    assert "broken.tsv" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    assert main(["budget", "--benchmarks", str(tmp_path / "missing"), "--out", str(stem)]) == 2
    (tmp_path / "empty").mkdir()
    assert main(["budget", "--benchmarks", str(tmp_path / "empty"), "--out", str(stem)]) == 2
