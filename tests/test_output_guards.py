"""No command replaces what it was not asked to write, and hand-edited tables, caches and
checkpoints are refused in one line naming the file.

- ``--out`` naming a folder, or a file another argument reads, is refused before anything
  is touched (the folder and the input stay as they were), and a directory output replaces
  only its own earlier output, never a folder holding files it does not write;
- a decomposition's, score cache's or checkpoint's metadata that was edited by hand (a list
  for an object, a word for a number, frames out of order) is an InputError naming it;
- whatever a library says, the error the user sees is one line.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from fixtures.scores import write_synthetic_decomposition

from lightning_pipe.atomic import atomic_path, named_paths, refuse_outputs_over_inputs
from lightning_pipe.capture import sensor_from_metadata
from lightning_pipe.cli import main
from lightning_pipe.errors import InputError, first_line
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.scores.cache import SCORES_FORMAT, ScoreChunk, read_scores, write_scores
from lightning_pipe.store import METADATA_KEY

LEVELS = [0.0, 0.5, 1.0]
LEVEL_PARAMS = json.dumps({"levels": LEVELS})


def _one_error_line(capsys) -> str:
    """The command's error for the user (the log handler's copy aside): exactly one line."""
    err = [line for line in capsys.readouterr().err.splitlines()
           if line.startswith("lightning-pipe ")]
    assert len(err) == 1, err
    return err[0]


# --- atomic outputs ---------------------------------------------------------------------------

def test_a_file_output_never_replaces_a_directory(tmp_path: Path):
    folder = tmp_path / "keep"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="is a directory"), atomic_path(folder) as tmp:
        tmp.write_text("a schedule")
    assert (folder / "notes.txt").read_text() == "mine"
    assert [p.name for p in tmp_path.iterdir()] == ["keep"]  # no temporary left


def test_a_directory_output_replaces_its_earlier_self(tmp_path: Path):
    out = tmp_path / "run"
    for text in ("first", "second"):
        with atomic_path(out) as tmp:
            tmp.mkdir()
            (tmp / "status.json").write_text(text)
    assert (out / "status.json").read_text() == "second"
    (out / ".snakemake_timestamp").write_text("")  # Snakemake's own mark is not foreign
    with atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / "status.json").write_text("third")
    assert (out / "status.json").read_text() == "third"


def test_a_directory_output_never_replaces_a_folder_holding_other_files(tmp_path: Path):
    data = tmp_path / "data"
    (data / "bags").mkdir(parents=True)
    (data / "bags" / "hall.mcap").write_text("a recording")
    (data / "left.npy").write_text("old")
    with pytest.raises(InputError, match=r"data: holds bags, which this output does not "
                                         r"write"), atomic_path(data) as tmp:
        tmp.mkdir()
        (tmp / "left.npy").write_text("new")
    assert (data / "bags" / "hall.mcap").read_text() == "a recording"
    assert (data / "left.npy").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]  # no temporary left
    many = tmp_path / "many"
    many.mkdir()
    for name in "abcde":
        (many / name).write_text(name)
    with pytest.raises(InputError, match="holds a, b, c and 2 more"), atomic_path(many) as tmp:
        tmp.mkdir()
    assert sorted(p.name for p in many.iterdir()) == list("abcde")


def test_a_directory_output_replaces_an_earlier_output_of_its_kind_with_other_entries(
        tmp_path: Path):
    """A smaller simulation (fewer scenes) or a run that failed this time (no trajectory)
    replaces the earlier one: both hold the same record file."""
    sim = tmp_path / "static"
    for scenes in (["scene0000", "scene0001"], ["scene0000"]):
        with atomic_path(sim) as tmp:
            tmp.mkdir()
            for scene in scenes:
                (tmp / scene).mkdir()
            (tmp / "manifest.json").write_text(json.dumps(scenes))
    assert sorted(p.name for p in sim.iterdir()) == ["manifest.json", "scene0000"]
    data = tmp_path / "data"
    data.mkdir()
    (data / "bag.mcap").write_text("a recording")
    with pytest.raises(InputError, match="holds bag.mcap"), atomic_path(data) as tmp:
        tmp.mkdir()
        (tmp / "manifest.json").write_text("[]")  # the record alone does not make it ours
    assert (data / "bag.mcap").read_text() == "a recording"


def test_named_paths_reads_every_form_the_commands_take(tmp_path: Path):
    a, b = tmp_path / "a.npz", tmp_path / "b.parquet"
    a.write_text("x")
    b.write_text("y")
    assert named_paths(str(a)) == [a]
    assert named_paths(f"seq={a}") == [a]
    assert named_paths(f"seq={a},{b}") == [a, b]
    assert named_paths([f"x={a}", str(b), "plain words"]) == [a, b]
    assert named_paths(3) == [] and named_paths(str(tmp_path / "missing")) == []
    assert named_paths('{"levels": [0.0, 1.0]}') == []  # --params
    assert named_paths("x" * 5000) == []  # longer than any file name


def test_an_output_naming_an_input_is_refused(tmp_path: Path):
    scores = tmp_path / "scores.npz"
    scores.write_text("cache")
    with pytest.raises(InputError, match="output is the input"):
        refuse_outputs_over_inputs({"scores": str(scores), "out": str(scores)})
    with pytest.raises(InputError, match="output is the input"):
        refuse_outputs_over_inputs({"sequence": [f"seq={scores}"], "out": str(scores)})
    refuse_outputs_over_inputs({"scores": str(scores), "out": str(tmp_path / "o.parquet")})


@pytest.fixture(scope="module")
def relit(tmp_path_factory) -> Path:
    return write_synthetic_decomposition(tmp_path_factory.mktemp("guards") / "relit.parquet",
                                         frames=4, height=24, width=32)


def test_a_command_refuses_to_write_over_its_input_and_leaves_it(relit: Path, tmp_path: Path,
                                                                 capsys):
    copy = tmp_path / "relit.parquet"
    copy.write_bytes(relit.read_bytes())
    assert main(["schedule-constant", "--decomposition", str(copy), "--name", "const050",
                 "--out", str(copy), "--params", LEVEL_PARAMS]) == 2
    assert "output is the input" in _one_error_line(capsys)
    assert copy.read_bytes() == relit.read_bytes()


def test_a_command_refuses_to_write_over_a_folder_and_leaves_it(relit: Path, tmp_path: Path,
                                                                capsys):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")
    assert main(["schedule-constant", "--decomposition", str(relit), "--name", "const050",
                 "--out", str(folder), "--params", LEVEL_PARAMS]) == 2
    assert "is a directory" in _one_error_line(capsys)
    assert (folder / "notes.txt").read_text() == "mine"


def test_a_directory_command_refuses_a_folder_of_other_files_and_leaves_it(
        relit: Path, tmp_path: Path, capsys):
    schedule = tmp_path / "const.parquet"
    assert main(["schedule-constant", "--decomposition", str(relit), "--name", "const050",
                 "--out", str(schedule), "--params", LEVEL_PARAMS]) == 0
    capsys.readouterr()
    folder = tmp_path / "work"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")
    render = ["slam-render", "--decomposition", str(relit), "--schedule", str(schedule),
              "--params", json.dumps({"mode": "mono"})]
    assert main([*render, "--out", str(folder)]) == 2
    assert "holds notes.txt but no render.json" in _one_error_line(capsys)
    assert [p.name for p in folder.iterdir()] == ["notes.txt"]
    rendered = tmp_path / "rendered"
    assert main([*render, "--out", str(rendered)]) == 0
    assert main([*render, "--out", str(rendered)]) == 0  # its own earlier output: replaced
    assert sorted(p.name for p in rendered.iterdir()) == ["left.npy", "render.json"]


def test_errors_are_one_line_whatever_the_library_says():
    assert first_line(ValueError("bad thing\n  at line 3\n  more")) == "bad thing …"
    assert first_line("one line") == "one line"
    assert first_line(KeyError()) == "KeyError"


# --- hand-edited decompositions ---------------------------------------------------------------

def _edit_metadata(src: Path, dst: Path, edit) -> Path:
    table = pq.read_table(src)
    meta = json.loads(table.schema.metadata[METADATA_KEY])
    raw = edit(meta)
    blob = raw if isinstance(raw, bytes) else json.dumps(raw).encode()
    pq.write_table(table.replace_schema_metadata({METADATA_KEY: blob}), dst)
    return dst


@pytest.mark.parametrize(("edit", "match"), [
    (lambda m: [m], "not a JSON object"),
    (lambda m: b"\xff\xfe{", "corrupt lightning_pipe metadata"),
    (lambda m: {**m, "arrays": [{"name": "ambient"}]}, "array entry"),
    (lambda m: {**m, "height": "abc"}, "height and width"),
    (lambda m: {**m, "light_colour": "red"}, "light_colour"),
])
def test_a_hand_edited_decomposition_is_refused_naming_it(relit: Path, tmp_path: Path, edit,
                                                          match):
    bad = _edit_metadata(relit, tmp_path / "bad.parquet", edit)
    with pytest.raises(InputError, match=match) as info:
        DecompositionTable(bad)
    assert str(bad) in str(info.value)


def _rewrite_column(src: Path, dst: Path, name: str, values: list[int]) -> Path:
    import pyarrow as pa

    table = pq.read_table(src)
    column = pa.array(values, type=table.schema.field(name).type)
    table = table.set_column(table.schema.get_field_index(name), name, column)
    pq.write_table(table, dst)
    return dst


@pytest.mark.parametrize(("name", "values"), [
    ("frame_index", [0, 1, 1, 2]),
    ("timestamp_ns", [0, 200_000_000, 100_000_000, 300_000_000]),
])
def test_frames_out_of_order_are_refused(relit: Path, tmp_path: Path, name: str, values):
    bad = _rewrite_column(relit, tmp_path / "bad.parquet", name, values)
    with pytest.raises(InputError, match=f"{name} does not increase at row 2"):
        DecompositionTable(bad)


def test_a_schedule_of_no_frames_is_refused(tmp_path: Path, capsys):
    empty = write_synthetic_decomposition(tmp_path / "empty.parquet", frames=0)
    out = tmp_path / "c.parquet"
    for command in (["schedule-constant", "--name", "const050"], ["schedule-feedback"]):
        assert main([*command, "--decomposition", str(empty), "--out", str(out),
                     "--params", LEVEL_PARAMS]) == 2
        assert "has no frames" in _one_error_line(capsys)
        assert not out.exists()


def test_unusable_sensor_metadata_names_the_table():
    with pytest.raises(InputError, match="unusable sensor metadata") as info:
        sensor_from_metadata({"sensor": {"black_level": "x"}}, "t.parquet")
    assert "t.parquet" in str(info.value)


# --- hand-edited score caches -----------------------------------------------------------------

@pytest.fixture()
def cache(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    chunk = ScoreChunk(D=rng.uniform(size=(3, 3)), M=rng.uniform(size=(2, 3, 3)),
                       levels=np.asarray(LEVELS), start=0, stop=3,
                       meta={"format": SCORES_FORMAT, "input": {"frames": 3}})
    path = tmp_path / "scores.npz"
    write_scores(path, chunk)
    return path


def _edit_cache(path: Path, **changes) -> Path:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    out = path.with_name("edited.npz")
    np.savez(out, **arrays)
    return out


@pytest.mark.parametrize(("changes", "match"), [
    ({"meta": np.asarray("[1, 2]")}, "not an object"),
    ({"start": np.asarray("zero")}, "start and stop"),
    ({"levels": np.asarray([0.0, np.nan, 1.0])}, "not increasing light levels"),
    ({"levels": np.asarray([0.0, 1.0, 0.5])}, "not increasing light levels"),
])
def test_a_hand_edited_score_cache_is_refused_naming_it(cache: Path, changes, match):
    bad = _edit_cache(cache, **changes)
    with pytest.raises(InputError, match=match) as info:
        read_scores(bad)
    assert str(bad) in str(info.value)


def test_calibration_refuses_a_sequence_twice_and_caches_of_other_levels(cache: Path,
                                                                        tmp_path: Path, capsys):
    rng = np.random.default_rng(1)
    two = tmp_path / "two_levels.npz"
    write_scores(two, ScoreChunk(D=rng.uniform(size=(3, 2)), M=rng.uniform(size=(2, 2, 2)),
                                 levels=np.asarray([0.0, 1.0]), start=0, stop=3,
                                 meta={"format": SCORES_FORMAT, "input": {"frames": 3}}))
    out = tmp_path / "calibration.json"
    params = json.dumps({"calibration": {"tracking_risk": {"weight": 0},
                                         "relit_trust": {"enabled": False}}})
    assert main(["oracle-calibrate", "--sequence", f"a={cache}", "--sequence", f"a={cache}",
                 "--out", str(out), "--params", params]) == 2
    assert "given twice" in _one_error_line(capsys)
    assert main(["oracle-calibrate", "--sequence", f"a={cache}", "--sequence", f"b={two}",
                 "--out", str(out), "--params", params]) == 2
    assert str(two) in _one_error_line(capsys)
    assert not out.exists()


# --- hand-edited checkpoints ------------------------------------------------------------------

def test_a_clid_checkpoint_with_an_unusable_image_size_is_refused(tmp_path: Path):
    from lightning_pipe.clid.checkpoint import read_checkpoint, save_checkpoint
    from lightning_pipe.clid.config import ModelConfig
    from lightning_pipe.clid.model import CLIDNet

    path = tmp_path / "model.pt"
    save_checkpoint(path, CLIDNet(ModelConfig(depth=1, base_channels=4)),
                    {"image_size": [24, 32]})
    assert read_checkpoint(path)["image_size"] == [24, 32]
    payload = torch.load(path, weights_only=True)
    payload["image_size"] = ["tall", 32]
    torch.save(payload, path)
    with pytest.raises(InputError, match="image_size") as info:
        read_checkpoint(path)
    assert str(path) in str(info.value)


def test_an_unreadable_checkpoint_is_one_line(tmp_path: Path):
    from lightning_pipe.clid.checkpoint import read_checkpoint

    path = tmp_path / "model.pt"
    path.write_bytes(b"\x80\x02 not a checkpoint at all")
    with pytest.raises(InputError, match="not a readable torch checkpoint") as info:
        read_checkpoint(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("command", ["simulate-static", "simulate-mit"])
def test_a_folder_of_other_files_is_refused_before_the_simulation_runs(
        tmp_path: Path, capsys, monkeypatch, command: str):
    """``--out data`` by mistake is refused at once, not after every still is rendered."""
    import lightning_pipe.sim.writers as writers

    def no_rendering(*args, **kwargs):
        raise AssertionError("the stills were rendered before the folder was checked")

    monkeypatch.setattr(writers, "still_views", no_rendering)
    data = tmp_path / "data"
    data.mkdir()
    (data / "hall.mcap").write_text("a recording")
    assert main([command, "--out", str(data), "--count", "1"]) == 2
    assert "holds hall.mcap but no manifest.json" in _one_error_line(capsys)
    assert [p.name for p in data.iterdir()] == ["hall.mcap"]
