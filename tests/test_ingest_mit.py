"""MIT Multi-Illumination layout -> training pairs; the EXR reader's checks."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.formats.exr import read_exr, write_exr
from lightning_pipe.ingest.mit import MIT_KIND, MitParams, crop_resize, ingest_mit
from lightning_pipe.store import TensorTableReader

SRC_H, SRC_W = 40, 60  # 2:3 like the real mips


def _write_channels(path, channels):
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(str(path))


def make_mit(root, scenes=("everett_kitchen1", "main_room2", "summer_hall3"), mip=2):
    rng = np.random.default_rng(1)
    for scene in scenes:
        (root / scene).mkdir(parents=True)
        flash = rng.uniform(0.0, 5.0, (SRC_H, SRC_W, 3)).astype(np.float32)
        write_exr(root / scene / f"dir_0_mip{mip}.exr", 0.2 * flash)
        write_exr(root / scene / f"dir_2_mip{mip}.exr", flash)
    return root


def digest(root):
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_pairs_are_resized_and_scaled(tmp_path):
    root = make_mit(tmp_path / "mit")
    (root / "incomplete_scene").mkdir()  # skipped, not fatal
    out = tmp_path / "mit.parquet"
    params = MitParams.from_json({"mip": 2, "height": 12, "width": 16, "clip": False})
    assert ingest_mit(root, out, params) == 3
    table = TensorTableReader(out, kind=MIT_KIND)
    assert table.metadata["scenes_skipped"] == ["incomplete_scene"]
    assert (table.metadata["height"], table.metadata["width"], table.metadata["mip"]) == (12, 16, 2)
    rows = next(table.iter_batches(["scene", "ambient", "flash", "scale"], batch_size=10))
    assert list(rows["scene"]) == ["everett_kitchen1", "main_room2", "summer_hall3"]
    assert rows["flash"].shape == (3, 12, 16, 3)
    for ambient, flash in zip(rows["ambient"], rows["flash"], strict=True):
        assert np.percentile(flash, 99.9) == pytest.approx(0.9, rel=1e-5)
        np.testing.assert_allclose(ambient, 0.2 * flash, rtol=1e-5)  # one factor for both


def test_split_max_scenes_and_clipping(tmp_path):
    root = make_mit(tmp_path / "mit")
    out = tmp_path / "mit.parquet"
    ingest_mit(root, out, MitParams.from_json({"mip": 2, "height": 8, "width": 12,
                                               "split": "train", "max_scenes": 1}))
    table = TensorTableReader(out, kind=MIT_KIND)
    rows = next(table.iter_batches(["scene", "flash"]))
    assert list(rows["scene"]) == ["main_room2"] and rows["flash"].max() <= 1.0


def test_crop_resize_keeps_aspect_without_distortion():
    image = np.zeros((40, 60, 3), np.float32)
    image[:, :10] = 1.0  # a bar on the left that a square crop removes
    out = crop_resize(image, 20, 20)
    assert out.shape == (20, 20, 3) and out.max() == 0.0
    ramp = np.broadcast_to(np.linspace(0, 1, 60, dtype=np.float32)[None, :, None], (40, 60, 3))
    resized = crop_resize(np.ascontiguousarray(ramp), 20, 30)
    assert np.all(np.diff(resized[0, :, 0]) > 0)


def test_exr_reader_accepts_rgb_layers_and_refuses_bad_channels(tmp_path):
    rgb = np.random.default_rng(0).uniform(0, 1, (6, 8, 3)).astype(np.float32)
    _write_channels(tmp_path / "combined.exr", {"RGB": rgb})
    np.testing.assert_array_equal(read_exr(tmp_path / "combined.exr"), rgb)
    _write_channels(tmp_path / "layer.exr",
                    {f"RGB.{c}": np.ascontiguousarray(rgb[..., i]) for i, c in enumerate("RGB")})
    np.testing.assert_array_equal(read_exr(tmp_path / "layer.exr"), rgb)
    _write_channels(tmp_path / "half.exr", {"RGB": rgb.astype(np.float16)})
    np.testing.assert_allclose(read_exr(tmp_path / "half.exr"), rgb, rtol=1e-3)
    _write_channels(tmp_path / "gray.exr", {"Y": rgb[..., 0].copy()})
    with pytest.raises(InputError, match=r"channels \['Y'\]; need R, G, B"):
        read_exr(tmp_path / "gray.exr")
    _write_channels(tmp_path / "depth.exr", {"RGB": rgb, "Z": rgb[..., 0].copy()})
    with pytest.raises(InputError, match="unexpected channels"):
        read_exr(tmp_path / "depth.exr")
    (tmp_path / "text.exr").write_text("not an exr")
    with pytest.raises(InputError, match="not an OpenEXR file"):
        read_exr(tmp_path / "text.exr")
    data = (tmp_path / "combined.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="cut.exr"):
        read_exr(tmp_path / "cut.exr")


def _nan_flash(root):
    flash = np.ones((SRC_H, SRC_W, 3), np.float32)
    flash[0, 0, 0] = np.nan
    _write_channels(root / "main_room2" / "dir_2_mip2.exr",
                    {c: np.ascontiguousarray(flash[..., i]) for i, c in enumerate("RGB")})


def _wrong_channels(root):
    _write_channels(root / "main_room2" / "dir_0_mip2.exr",
                    {"R": np.ones((SRC_H, SRC_W), np.float32),
                     "G": np.ones((SRC_H, SRC_W), np.float32)})


def _size_mismatch(root):
    write_exr(root / "main_room2" / "dir_2_mip2.exr", np.ones((SRC_H // 2, SRC_W // 2, 3)))


def _black_flash(root):
    write_exr(root / "main_room2" / "dir_2_mip2.exr", np.zeros((SRC_H, SRC_W, 3)))


BAD_MIT = {
    "nan": (_nan_flash, "main_room2/dir_2_mip2.exr: 1 pixels hold NaN"),
    "wrong channels": (_wrong_channels, r"main_room2/dir_0_mip2.exr: channels \['G', 'R'\]"),
    "size mismatch": (_size_mismatch, "main_room2/dir_2_mip2.exr: is 30x20 but dir_0_mip2.exr "
                                      "is 60x40"),
    "black flash": (_black_flash, "main_room2/dir_2_mip2.exr: flash image is black"),
}


@pytest.mark.parametrize("case", list(BAD_MIT))
def test_bad_mit_inputs_fail_cleanly(tmp_path, capsys, case):
    import re

    damage, message = BAD_MIT[case]
    root = make_mit(tmp_path / "mit")
    damage(root)
    before = digest(root)
    out = tmp_path / "ingest" / "mit.parquet"
    rc = main(["ingest-mit", "--root", str(root), "--out", str(out),
               "--params", '{"mip": 2, "height": 8, "width": 12}'])
    err = capsys.readouterr().err
    assert rc != 0 and re.search(message, err), err
    assert not out.exists() and (not out.parent.exists() or not list(out.parent.iterdir()))
    assert digest(root) == before


def test_an_output_on_one_of_the_datasets_exr_files_is_refused(tmp_path, capsys):
    root = make_mit(tmp_path / "mit")
    before = digest(root)
    rc = main(["ingest-mit", "--root", str(root), "--out", str(root / "main_room2/dir_0_mip2.exr"),
               "--params", '{"mip": 2, "height": 8, "width": 12}'])
    assert rc == 2 and "output is the input" in capsys.readouterr().err
    assert digest(root) == before


def test_empty_root_and_bad_params(tmp_path):
    (tmp_path / "mit").mkdir()
    with pytest.raises(InputError, match="no scene folder holds"):
        ingest_mit(tmp_path / "mit", tmp_path / "m.parquet", MitParams())
    with pytest.raises(ConfigError) as info:
        MitParams.from_json({"height": 0})
    assert info.value.key == "height"
    with pytest.raises(ConfigError) as info:
        MitParams.from_json({"splitt": "train"})
    assert info.value.key == "splitt"
