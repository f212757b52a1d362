"""DNG stills (+ EXR ground truth) -> static table, and the bad stills it must refuse."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from lightning_pipe.cli import main
from lightning_pipe.errors import ConfigError, InputError
from lightning_pipe.formats.dng import read_dng, write_dng
from lightning_pipe.formats.exr import write_exr
from lightning_pipe.ingest.static import STATIC_KIND, ingest_static
from lightning_pipe.sensor import SensorModel, mosaic
from lightning_pipe.store import TensorTableReader

H, W = 24, 28  # LibRaw reads nothing under 22 px a side
SENSOR = SensorModel(cfa="GRBG", black_level=100, white_level=4000)
LEVELS = [0.0, 0.5, 1.0]


def ambient(scene: int) -> np.ndarray:
    return np.broadcast_to(np.array([0.1, 0.05 * (scene + 1), 0.2], np.float32), (H, W, 3))


def light(scene: int) -> np.ndarray:
    return np.broadcast_to(np.array([0.3, 0.2, 0.1 + 0.1 * scene], np.float32), (H, W, 3))


def make_static(root, scenes=("kitchen", "office"), ground_truth=True, percent_levels=False):
    root.mkdir(parents=True, exist_ok=True)
    levels = [round(v * 100) for v in LEVELS] if percent_levels else LEVELS
    (root / "manifest.json").write_text(json.dumps(
        {"scenes": list(scenes), "levels": levels, "height": H, "width": W}))
    for s, scene in enumerate(scenes):
        (root / scene).mkdir(exist_ok=True)
        for level in LEVELS:
            linear = np.ascontiguousarray(ambient(s) + level * light(s))
            write_dng(root / scene / f"level_{round(level * 100):03d}.dng",
                      SENSOR.to_dn(mosaic(linear, SENSOR.cfa), None), SENSOR)
        if ground_truth:
            write_exr(root / scene / "ambient.exr", ambient(s))
            write_exr(root / scene / "light.exr", light(s))
    return root


def digest(root) -> dict[str, str]:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("percent_levels", [False, True])
def test_static_table_rows_and_values(tmp_path, percent_levels):
    root = make_static(tmp_path / "static", percent_levels=percent_levels)
    out = tmp_path / "ingest" / "static.parquet"
    assert ingest_static(root, out, {}) == 2 * (3 + 2)
    table = TensorTableReader(out, kind=STATIC_KIND)
    meta = table.metadata
    assert (meta["height"], meta["width"]) == (H, W) and meta["levels"] == LEVELS
    assert meta["scenes"] == ["kitchen", "office"] and meta["sensor"]["cfa"] == "GRBG"
    assert (meta["sensor"]["black_level"], meta["sensor"]["white_level"]) == (100, 4000)
    rows = next(table.iter_batches(["scene", "role", "level", "image"], batch_size=100))
    roles = list(zip(rows["scene"], rows["role"], strict=True))
    assert roles[:5] == [("kitchen", "capture")] * 3 + [("kitchen", "ambient_gt"),
                                                        ("kitchen", "light_gt")]
    for scene, role, level, image in zip(rows["scene"], rows["role"], rows["level"],
                                         rows["image"], strict=True):
        s = ["kitchen", "office"].index(scene)
        if role == "capture":
            expected = np.clip(ambient(s) + level * light(s), 0, 1)
            np.testing.assert_allclose(image, expected, atol=1.01 / SENSOR.dn_range)
        else:
            assert np.isnan(level)
            np.testing.assert_array_equal(image, ambient(s) if role == "ambient_gt" else light(s))


def test_static_without_ground_truth_and_scene_subset(tmp_path):
    root = make_static(tmp_path / "static", ground_truth=False)
    manifest = json.loads((root / "manifest.json").read_text())
    (root / "manifest.json").write_text(json.dumps({**manifest, "sensor": {"full_well_e": 1234}}))
    out = tmp_path / "static.parquet"
    assert ingest_static(root, out, {"scenes": ["office"],
                                     "sensor": {"read_noise_e": 2.5}}) == 3
    sensor = TensorTableReader(out).metadata["sensor"]
    assert (sensor["full_well_e"], sensor["read_noise_e"], sensor["black_level"]) == \
        (1234, 2.5, 100)
    with pytest.raises(ConfigError, match="scenes"):
        ingest_static(root, out, {"scenes": ["garage"]})


def _not_raw(root):
    (root / "kitchen" / "level_050.dng").write_bytes(b"II*\x00 this is not a raw file" * 20)


def _small_level(root):
    write_dng(root / "office" / "level_100.dng", np.full((H - 2, W), 500, np.uint16), SENSOR)


def _nan_exr(root):
    bad = np.array(light(0))
    bad[3, 4, 1] = np.nan
    import OpenEXR

    channels = {c: np.ascontiguousarray(bad[..., i]) for i, c in enumerate("RGB")}
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 channels).write(str(root / "kitchen" / "light.exr"))


def _missing_level(root):
    (root / "office" / "level_000.dng").unlink()


def _half_ground_truth(root):
    (root / "office" / "light.exr").unlink()


def _other_black_level(root):
    other = SensorModel(cfa="GRBG", black_level=50, white_level=4000)
    write_dng(root / "office" / "level_050.dng", np.full((H, W), 500, np.uint16), other)


BAD_STATIC = {
    "not a raw file": (_not_raw, "kitchen/level_050.dng: not a readable RAW file"),
    "size mismatch between levels": (_small_level, "office/level_100.dng: is 28x22.*mismatched"),
    "exr with NaN": (_nan_exr, "kitchen/light.exr: 1 pixels hold NaN"),
    "missing level": (_missing_level, "office/level_000.dng: RAW still .* is missing"),
    "half ground truth": (_half_ground_truth, "office: has only one of"),
    "inconsistent stills": (_other_black_level, "office/level_050.dng: CFA/black/white"),
}


@pytest.mark.parametrize("case", list(BAD_STATIC))
def test_bad_static_inputs_fail_cleanly(tmp_path, capsys, case):
    import re

    damage, message = BAD_STATIC[case]
    root = make_static(tmp_path / "static")
    damage(root)
    before = digest(root)
    out = tmp_path / "ingest" / "static.parquet"
    rc = main(["ingest-static", "--root", str(root), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc != 0 and re.search(message, err), err
    assert not out.exists() and (not out.parent.exists() or not list(out.parent.iterdir()))
    assert digest(root) == before


def test_bad_manifest(tmp_path):
    root = make_static(tmp_path / "static")
    (root / "manifest.json").write_text(json.dumps({"scenes": ["kitchen"], "levels": [0.5]}))
    with pytest.raises(InputError, match="lacks"):
        ingest_static(root, tmp_path / "s.parquet", {})
    (root / "manifest.json").write_text("{")
    with pytest.raises(InputError, match="not valid JSON"):
        ingest_static(root, tmp_path / "s.parquet", {})


@pytest.mark.parametrize("target", ["manifest.json", "kitchen/level_050.dng",
                                    "office/light.exr"])
def test_an_output_on_one_of_the_datasets_files_is_refused(tmp_path, capsys, target):
    """--out inside the dataset must not replace its manifest, a still or a ground-truth EXR
    (found by a review: the manifest became a Parquet file)."""
    root = make_static(tmp_path / "static")
    before = digest(root)
    rc = main(["ingest-static", "--root", str(root), "--out", str(root / target)])
    assert rc == 2 and "output is the input" in capsys.readouterr().err
    assert digest(root) == before


@pytest.mark.parametrize(("manifest", "needle"), [
    ({"scenes": [".."], "levels": LEVELS}, "'scenes' must be a non-empty list of names"),
    ({"scenes": ["kitchen"], "levels": [0.5, 0.504]}, "name one still file twice"),
])
def test_manifest_names_that_would_leave_the_root_or_collide_are_refused(tmp_path, manifest,
                                                                          needle):
    root = make_static(tmp_path / "static")
    (root / "manifest.json").write_text(json.dumps({**manifest, "height": H, "width": W}))
    with pytest.raises(InputError, match=needle):
        ingest_static(root, tmp_path / "s.parquet", {})
    assert not (tmp_path / "s.parquet").exists()


def test_read_dng_refuses_a_tiff_photo(tmp_path):
    import tifffile

    path = tmp_path / "photo.dng"
    tifffile.imwrite(path, np.zeros((8, 8, 3), np.uint8), photometric="rgb")
    with pytest.raises(InputError, match="photo.dng"):
        read_dng(path)
