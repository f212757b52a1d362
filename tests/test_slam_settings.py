"""SLAM params checks and the ORB-SLAM3 settings file (types ORB-SLAM3 insists on)."""

from __future__ import annotations

import re

import pytest

from lightning_pipe.errors import ConfigError
from lightning_pipe.slam.settings import orbslam3_settings_text, pace_seconds, slam_params

INTR = {"fx": 240.0, "fy": 240.0, "cx": 159.5, "cy": 119.5}


def test_defaults_and_pacing():
    p = slam_params({})
    assert p["backend"] == "orbslam3" and p["mode"] == "mono" and p["repeats"] == 3
    assert pace_seconds(p) == pytest.approx(0.030)
    assert pace_seconds(slam_params({"mode": "stereo"})) == 0.0
    assert pace_seconds(slam_params({"mode": "stereo", "pace_ms": 20})) == pytest.approx(0.02)


@pytest.mark.parametrize("raw, key", [
    ({"mode": "rgbd"}, "slam.mode"),
    ({"backend": "dso"}, "slam.backend"),
    ({"repeats": 0}, "slam.repeats"),
    ({"repeats": 2.5}, "slam.repeats"),
    ({"fps": 9.5}, "slam.fps"),
    ({"pace_ms": -1}, "slam.pace_ms"),
    ({"timeout_s": float("nan")}, "slam.timeout_s"),
    ({"orb": {"n_features": "many"}}, "slam.orb.n_features"),
    ({"orb": {"nfeatures": 10}}, "slam.orb.nfeatures"),
    ({"sensor_noise": "yes"}, "slam.sensor_noise"),
    ({"typo": 1}, "slam.typo"),
    ({"backend": "external"}, "slam.external.command"),
    ({"backend": "external", "external": {"command": "x", "trajectory": "t",
                                          "timestamps": "frames"}},
     "slam.external.timestamps"),
    ({"backend": "external", "mode": "stereo", "external": {"command": "x", "trajectory": "t"}},
     "slam.mode"),
])
def test_bad_params_name_the_key(raw, key):
    with pytest.raises(ConfigError) as info:
        slam_params(raw)
    assert info.value.key == key


def _values(text: str) -> dict[str, str]:
    return dict(re.findall(r"^([A-Za-z0-9_.]+):\s*(.*)$", text, flags=re.M))


def test_mono_settings_types():
    text = orbslam3_settings_text(INTR, 320, 240, 10, slam_params({}))
    v = _values(text)
    assert text.startswith("%YAML:1.0")
    assert v["File.version"] == '"1.0"' and v["Camera.type"] == '"PinHole"'
    assert v["Camera.fps"] == "10"                      # an integer, or ORB-SLAM3 exits
    assert v["Camera1.fx"] == "240.0" and v["Camera.width"] == "320"
    assert "." in v["ORBextractor.scaleFactor"] and v["ORBextractor.nFeatures"] == "1000"
    assert "Camera2.fx" not in v and "Stereo.T_c1_c2" not in v
    assert all(f"Viewer.{k}" in v for k in ("KeyFrameSize", "ViewpointF", "CameraSize"))


def test_stereo_settings_two_pinholes_and_baseline():
    text = orbslam3_settings_text(INTR, 320, 240, 10, slam_params({"mode": "stereo"}),
                                  baseline_m=0.12)
    v = _values(text)
    assert v["Camera2.fx"] == v["Camera1.fx"] and v["Camera2.cy"] == v["Camera1.cy"]
    assert '"Rectified"' not in text
    assert "data: [1.0, 0.0, 0.0, 0.12, 0.0, 1.0" in text
    with pytest.raises(ValueError, match="baseline"):
        orbslam3_settings_text(INTR, 320, 240, 10, slam_params({}), baseline_m=-1.0)
    with pytest.raises(ValueError, match="intrinsics.fx"):
        orbslam3_settings_text({**INTR, "fx": 0}, 320, 240, 10, slam_params({}))
