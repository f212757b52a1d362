"""bench/clid_fingerprint.py: each digest sees the data and nothing around it, and the
comparison names the first step of the chain where two jobs part."""

import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import clid_fingerprint as fp  # noqa: E402


def test_tree_digest_sees_names_and_bytes(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        (root / "s0").mkdir(parents=True)
        (root / "s0" / "x.dng").write_bytes(b"raw")
        (root / "manifest.json").write_text("{}")
    assert fp.tree_digest(a) == fp.tree_digest(b)
    (b / "s0" / "x.dng").write_bytes(b"raX")
    assert fp.tree_digest(a) != fp.tree_digest(b)
    (b / "s0" / "x.dng").write_bytes(b"raw")
    (b / "s0" / "x.dng").rename(b / "s0" / "y.dng")
    assert fp.tree_digest(a) != fp.tree_digest(b)


def test_table_digest_ignores_metadata_not_data(tmp_path):
    table = pa.table({"frame": [0, 1, 2], "v": [0.5, 0.25, 1.0]})
    pq.write_table(table.replace_schema_metadata({"written": "09:00"}), tmp_path / "a.parquet")
    pq.write_table(table.replace_schema_metadata({"written": "10:00"}), tmp_path / "b.parquet")
    pq.write_table(table.set_column(1, "v", pa.array([0.5, 0.25, 0.9])), tmp_path / "c.parquet")
    assert fp.table_digest(tmp_path / "a.parquet") == fp.table_digest(tmp_path / "b.parquet")
    assert fp.table_digest(tmp_path / "a.parquet") != fp.table_digest(tmp_path / "c.parquet")


def test_checkpoint_digest_is_the_tensors(tmp_path):
    weights = {"w": torch.arange(6.0).reshape(2, 3), "b": torch.zeros(3)}
    torch.save({"state_dict": weights, "time": 1.0}, tmp_path / "a.pt")
    torch.save({"time": 1.0, "state_dict": dict(reversed(weights.items()))}, tmp_path / "b.pt")
    changed = {**weights, "b": torch.tensor([0.0, 0.0, 1e-7])}
    torch.save({"state_dict": changed, "time": 1.0}, tmp_path / "c.pt")
    assert fp.checkpoint_digest(tmp_path / "a.pt") == fp.checkpoint_digest(tmp_path / "b.pt")
    assert fp.checkpoint_digest(tmp_path / "a.pt") != fp.checkpoint_digest(tmp_path / "c.pt")


def test_compare_names_the_first_step_that_differs():
    chain = [{"step": s, "path": p, "sha256": "0"} for s, p in fp.CHAIN]
    a = {"chain": chain}
    b = {"chain": [dict(c) for c in chain]}
    assert fp.compare(a, b) == "every step of the chain is identical"
    b["chain"][4]["sha256"] = "1"
    b["chain"][5]["sha256"] = "1"
    assert "pre-trained checkpoint" in fp.compare(a, b)
