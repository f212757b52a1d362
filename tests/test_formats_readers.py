"""Readers of the raw formats: image payload layout, bag opening checks, CameraInfo."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.errors import InputError
from lightning_pipe.formats.encodings import ENCODINGS
from lightning_pipe.formats.rosbag import (
    BagReader,
    PinholeCalibration,
    calibration_from_camera_info,
    image_pixels,
)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(ENCODINGS)), height=st.integers(1, 6),
       width=st.integers(1, 7), padding=st.integers(0, 5), big=st.booleans(),
       seed=st.integers(0, 1000))
def test_image_pixels_honours_step_and_byte_order(name, height, width, padding, big, seed):
    spec = ENCODINGS[name]
    shape = spec.shape(height, width)
    pixels = np.random.default_rng(seed).integers(0, np.iinfo(spec.dtype).max + 1, shape,
                                                  dtype=spec.dtype)
    rows = pixels.astype(spec.dtype.newbyteorder(">" if big else "<")).reshape(height, -1)
    raw = np.pad(rows.view(np.uint8), ((0, 0), (0, padding)))
    msg = SimpleNamespace(height=height, width=width, step=raw.shape[1], is_bigendian=int(big),
                          data=raw.tobytes())
    np.testing.assert_array_equal(image_pixels(msg, spec), pixels)


def test_image_pixels_refuses_short_payloads():
    spec = ENCODINGS["bayer_rggb16"]
    msg = SimpleNamespace(height=4, width=4, step=8, is_bigendian=0, data=bytes(31))
    with pytest.raises(ValueError, match="holds 31 bytes"):
        image_pixels(msg, spec)
    msg = SimpleNamespace(height=4, width=4, step=6, is_bigendian=0, data=bytes(32))
    with pytest.raises(ValueError, match="step 6"):
        image_pixels(msg, spec)


def test_calibration_from_camera_info_reads_baseline():
    cal = PinholeCalibration(64, 48, 50.0, 51.0, 31.5, 23.5, baseline_m=0.2)
    to_ns = SimpleNamespace
    left = to_ns(**{k: v for k, v in cal.camera_info(0, "cam0").items() if k != "header"})
    right = to_ns(**{k: v for k, v in cal.camera_info(0, "cam1", True).items() if k != "header"})
    assert calibration_from_camera_info(left, right) == cal
    assert calibration_from_camera_info(left, None).baseline_m == 0.0


def test_bag_reader_refuses_non_bags(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        BagReader(tmp_path / "missing.mcap")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="not an MCAP file"):
        BagReader(empty)
    only_magic = tmp_path / "magic.mcap"
    only_magic.write_bytes(b"\x89MCAP0\r\n" * 2)
    with pytest.raises(InputError, match="corrupt MCAP|no summary"):
        BagReader(only_magic)
