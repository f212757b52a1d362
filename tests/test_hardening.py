# SPDX-License-Identifier: GPL-3.0-or-later
"""Bad input as it comes (issue 13): one-line errors, all outputs or none, an output that
is an input, oversized image data, bags without CameraInfo, duplicate ground-truth stamps."""

from __future__ import annotations

import logging
import os

import numpy as np
import pytest
from test_ingest_sequence import CAL, T0, make_bag, sha

from lightning_pipe.cli import main
from lightning_pipe.errors import InputError
from lightning_pipe.formats.rosbag import SequenceBagWriter, Topics
from lightning_pipe.frames import FrameTable
from lightning_pipe.ingest.sequence import SequenceParams, ingest_sequence
from lightning_pipe.trajectory import read_tum


def _one_line(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith(f"lightning-pipe {command}: error:")]
    assert len(errors) == 1, err
    assert "Traceback" not in "\n".join(err)
    return errors[0]


# --- OSError -> one line, exit 2 ---------------------------------------------------------

def test_unwritable_output_is_one_line(tmp_path, capsys):
    bag = make_bag(tmp_path / "run.mcap", frames=3)
    blocker = tmp_path / "file"
    blocker.write_text("a file where a directory should be")
    code = main(["ingest-sequence", "--bag", str(bag), "--out", str(blocker / "f.parquet")])
    assert code == 2
    line = _one_line(capsys, "ingest-sequence")
    assert str(blocker) in line
    assert blocker.read_text().startswith("a file")


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores directory permissions")
def test_read_only_directory_is_one_line(tmp_path, capsys):
    bag = make_bag(tmp_path / "run.mcap", frames=3)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["ingest-sequence", "--bag", str(bag), "--out", str(ro / "f.parquet")]) == 2
        assert "Permission denied" in _one_line(capsys, "ingest-sequence")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


# --- all outputs or none -------------------------------------------------------------------

def test_blocked_gt_tum_publishes_no_frame_table(tmp_path, capsys):
    bag = make_bag(tmp_path / "run.mcap", frames=3)
    out = tmp_path / "frames" / "capture.parquet"
    blocked = tmp_path / "gt_is_a_dir"
    blocked.mkdir()
    (blocked / "keep").write_text("x")
    assert main(["ingest-sequence", "--bag", str(bag), "--out", str(out),
                 "--gt-tum", str(blocked)]) == 2
    _one_line(capsys, "ingest-sequence")
    assert not out.exists()
    assert (blocked / "keep").read_text() == "x"
    assert not [p for p in tmp_path.rglob("*") if ".tmp-" in p.name]


def test_gt_tum_under_a_file_publishes_nothing(tmp_path, capsys):
    bag = make_bag(tmp_path / "run.mcap", frames=3)
    out = tmp_path / "capture.parquet"
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["ingest-sequence", "--bag", str(bag), "--out", str(out),
                 "--gt-tum", str(blocker / "gt.tum")]) == 2
    assert str(blocker) in _one_line(capsys, "ingest-sequence")
    assert not out.exists()


# --- an output equal to an input -----------------------------------------------------------

@pytest.mark.parametrize("which", ["out", "gt", "link"])
def test_output_equal_to_input_is_refused(tmp_path, capsys, which):
    bag = make_bag(tmp_path / "run.mcap", frames=3)
    before = sha(bag)
    args = ["ingest-sequence", "--bag", str(bag), "--out", str(tmp_path / "f.parquet")]
    if which == "out":
        args[4] = str(bag)
    elif which == "gt":
        args += ["--gt-tum", str(tmp_path / "sub" / ".." / "run.mcap")]
    else:
        link = tmp_path / "link.mcap"
        link.symlink_to(bag)
        args[4] = str(link)
    assert main(args) == 2
    assert "output is the input" in _one_line(capsys, "ingest-sequence")
    assert sha(bag) == before


# --- image data longer than step·height ----------------------------------------------------

def test_oversized_image_data_is_refused_naming_the_stamp(tmp_path, capsys):
    def extra(bag: SequenceBagWriter) -> None:
        msg = bag._image_message(T0 + 10 * 50_000_000, "cam0",
                                 np.zeros((CAL.height, CAL.width), np.uint16))
        msg["data"] = bytes(msg["data"]) + b"\0" * 64
        bag.write_raw(bag.topics.image, "image", msg, T0 + 10 * 50_000_000)

    bag = make_bag(tmp_path / "run.mcap", frames=3, stereo=False, extra=extra)
    out = tmp_path / "f.parquet"
    assert main(["ingest-sequence", "--bag", str(bag), "--out", str(out)]) == 2
    line = _one_line(capsys, "ingest-sequence")
    assert f"stamp {T0 + 10 * 50_000_000} ns" in line and "step·height" in line
    assert not out.exists()


# --- bags without CameraInfo: intrinsics from config ----------------------------------------

NO_INFO = Topics(camera_info="/nowhere/camera_info", camera_info_right="/nowhere/right_info")
GIVEN = {"fx": CAL.fx, "fy": CAL.fy, "cx": CAL.cx, "cy": CAL.cy}


def _bag_without_camera_info(tmp_path, stereo: bool = False):
    from test_ingest_sequence import DEFAULT_SENSOR, frame_dn, pose

    path = tmp_path / "noinfo.mcap"
    with SequenceBagWriter(path, CAL, DEFAULT_SENSOR, topics=NO_INFO, stereo=stereo) as bag:
        for i in range(4):
            stamp = T0 + i * 50_000_000
            bag.write_frame(stamp, frame_dn(i, DEFAULT_SENSOR),
                            frame_dn(i, DEFAULT_SENSOR, True) if stereo else None, 0.5)
            bag.write_pose(stamp, pose(i))
    # the default topics see no CameraInfo in this bag
    return path


def test_bag_without_camera_info_needs_intrinsics(tmp_path):
    bag = _bag_without_camera_info(tmp_path)
    with pytest.raises(InputError, match="intrinsics"):
        ingest_sequence(bag, tmp_path / "f.parquet", None,
                        SequenceParams.from_json({"stereo": False}))


def test_bag_without_camera_info_uses_config_intrinsics(tmp_path):
    bag = _bag_without_camera_info(tmp_path)
    out = tmp_path / "f.parquet"
    params = SequenceParams.from_json({"stereo": False, "intrinsics": {**GIVEN, "fx": 31.5}})
    plan = ingest_sequence(bag, out, tmp_path / "gt.tum", params)
    assert plan.intrinsics_from == "config"
    table = FrameTable(out)
    assert table.metadata["intrinsics"]["fx"] == 31.5
    assert table.metadata["intrinsics_from"] == "config"


def test_stereo_without_camera_info_needs_a_baseline(tmp_path):
    bag = _bag_without_camera_info(tmp_path, stereo=True)
    with pytest.raises(InputError, match="camera_info"):
        ingest_sequence(bag, tmp_path / "f.parquet", None,
                        SequenceParams.from_json({"stereo": True, "intrinsics": GIVEN}))
    plan = ingest_sequence(bag, tmp_path / "g.parquet", None, SequenceParams.from_json(
        {"stereo": True, "intrinsics": {**GIVEN, "baseline_m": 0.1}}))
    assert plan.stereo and plan.calibration.baseline_m == pytest.approx(0.1)


def test_config_intrinsics_disagreeing_with_camera_info_warn(tmp_path, caplog):
    bag = make_bag(tmp_path / "run.mcap", frames=3, stereo=False)
    with caplog.at_level(logging.WARNING):
        plan = ingest_sequence(bag, tmp_path / "f.parquet", None, SequenceParams.from_json(
            {"stereo": False, "intrinsics": {**GIVEN, "fx": 2 * CAL.fx}}))
    assert plan.calibration.fx == CAL.fx and plan.intrinsics_from == "camera_info"
    assert "disagree" in caplog.text and "fx" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        ingest_sequence(bag, tmp_path / "g.parquet", None, SequenceParams.from_json(
            {"stereo": False, "intrinsics": GIVEN}))
    assert "disagree" not in caplog.text


def test_bad_intrinsics_name_the_key():
    from lightning_pipe.errors import ConfigError

    with pytest.raises(ConfigError, match="intrinsics"):
        SequenceParams.from_json({"intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 1.0}})
    with pytest.raises(ConfigError, match="intrinsics.fxx"):
        SequenceParams.from_json({"intrinsics": {**GIVEN, "fxx": 1.0}})


# --- ground-truth stamps -------------------------------------------------------------------

def _tum(path, stamps):
    path.write_text("".join(f"{t} 0 0 {i} 0 0 0 1\n" for i, t in enumerate(stamps)))
    return path


def test_duplicate_stamps_keep_the_first_and_warn(tmp_path, caplog):
    path = _tum(tmp_path / "gt.tum", [1.0, 1.1, 1.1, 1.2, 1.2, 1.3])
    with caplog.at_level(logging.WARNING):
        t, poses = read_tum(path, ordered=True, what="ground-truth")
    assert list(t) == [1.0, 1.1, 1.2, 1.3]
    assert list(poses[:, 2]) == [0, 1, 3, 5]   # the first pose of each stamp
    assert "2 duplicate" in caplog.text and "line(s) 3, 5" in caplog.text


def test_backwards_stamp_is_an_error_naming_the_line(tmp_path):
    path = _tum(tmp_path / "gt.tum", [1.0, 1.1, 1.05, 1.2])
    with pytest.raises(InputError, match="line 3"):
        read_tum(path, ordered=True)


def test_evaluate_accepts_duplicate_ground_truth(tmp_path, capsys):
    stamps = [round(0.1 * i, 1) for i in range(30)]
    gt = _tum(tmp_path / "gt.tum", stamps[:10] + [stamps[9]] + stamps[10:])
    est = _tum(tmp_path / "est.tum", stamps)
    assert main(["evaluate", "--gt", str(gt), "--est", str(est)]) == 0, capsys.readouterr().err
    assert '"C"' in capsys.readouterr().out
    back = _tum(tmp_path / "back.tum", [0.0, 0.2, 0.1] + stamps[3:])
    assert main(["evaluate", "--gt", str(back), "--est", str(est)]) == 2
    assert "line 3" in _one_line(capsys, "evaluate")


@pytest.mark.parametrize("metadata, arrays, message", [
    ({"width": 8}, [(6, 8, 3)], "metadata height and width must be positive integers"),
    ({"height": 6, "width": 8}, [(6, 4, 3)], r"array 'image': shape \(6, 4, 3\); frames are"),
    ({"height": 6, "width": 8, "stereo": True}, [(6, 8, 3)], "'image_right': no such column"),
])
def test_a_frame_table_at_odds_with_its_own_size_is_refused(tmp_path, metadata, arrays, message):
    """Like a decomposition: one line naming the file, not a KeyError or frames of another
    size passed on."""
    from lightning_pipe.frames import FRAMES_KIND, SCALARS
    from lightning_pipe.store import ArraySpec, TensorTableWriter

    path = tmp_path / "f.parquet"
    specs = [ArraySpec(name, shape) for name, shape in zip(("image", "image_right"), arrays, strict=False)]
    with TensorTableWriter(path, FRAMES_KIND, specs, SCALARS, metadata) as writer:
        writer.append(**{name: 0 for name in SCALARS},
                      **{s.name: np.zeros(s.shape, np.float32) for s in specs})
    with pytest.raises(InputError, match=message) as err:
        FrameTable(path)
    assert str(path) in str(err.value)
