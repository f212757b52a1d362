"""Physics of the virtual robot's renderer: co-located highlight, inverse square, linearity."""

from __future__ import annotations

import numpy as np
import pytest

from lightning_pipe.sim.motion import look_rotation
from lightning_pipe.sim.raycast import PinholeCamera, cast, screen_boxes
from lightning_pipe.sim.render import OnboardLight, Renderer, render_views
from lightning_pipe.sim.scenarios import build_scenario
from lightning_pipe.sim.scene import PLANE_AXES, Material, SceneBuilder


def _wall_scene(material: Material, wall_x: float = 5.0):
    """A big box room; the camera at the origin looks along +x at the wall x = wall_x."""
    b = SceneBuilder("wall")
    b.add_materials([material])
    b.room("box", (-1.0, wall_x), (-20.0, 20.0), 20.0, material.name, material.name,
           material.name)
    return b.build()


def _pose_looking_x(eye=(0.0, 0.0, 10.0)) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = look_rotation(np.zeros(1), np.zeros(1), np.zeros(1))[0]
    pose[:3, 3] = eye
    return pose


FLAT_MATTE = Material("flat", "paint", gain=0.0, offset=0.5)
GLOSSY = Material("gloss", "paint", gain=0.0, offset=0.02, specular=0.5, shininess=300)


def _render(scene, light: OnboardLight, pose: np.ndarray, camera: PinholeCamera):
    renderer = Renderer(scene, camera, light, exposure=1.0)
    (ambient, flash), = render_views(renderer, pose, stereo=False)
    return ambient, flash


def test_both_cameras_see_the_same_led_midway_between_them():
    # LED midway between the cameras (x offset = baseline / 2): on a frontal flat wall the
    # right camera's light pattern is the left one mirrored left-right.
    scene = _wall_scene(FLAT_MATTE, wall_x=2.0)
    light = OnboardLight(offset_m=(0.06, -0.03, 0.0))
    renderer = Renderer(scene, PinholeCamera(64, 48, 48.0, 48.0), light, exposure=1.0)
    (_, s_left), (_, s_right) = render_views(renderer, _pose_looking_x(), stereo=True)
    np.testing.assert_allclose(s_right, s_left[:, ::-1], rtol=1e-4)
    assert not np.allclose(s_left, s_left[:, ::-1], rtol=1e-3)  # not symmetric by itself


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.06, -0.03, 0.0)])
def test_colocated_highlight_sits_at_the_mirror_point(offset):
    camera = PinholeCamera(161, 121, 120.0, 120.0)  # odd size: the centre is a pixel
    distance = 1.5
    scene = _wall_scene(GLOSSY, wall_x=distance)
    light = OnboardLight(offset_m=offset)
    _, flash = _render(scene, light, _pose_looking_x(), camera)
    y, x = np.unravel_index(np.argmax(flash.sum(axis=-1)), flash.shape[:2])
    # Blinn-Phong peaks where the half vector is the normal: the point on the wall midway
    # between the camera's and the light's feet, i.e. offset / 2 in the camera frame.
    cx, cy = camera.principal_point
    expected_x = cx + camera.fx * offset[0] / 2 / distance
    expected_y = cy + camera.fy * offset[1] / 2 / distance
    assert abs(x - expected_x) <= 1.0 and abs(y - expected_y) <= 1.0
    if offset == (0.0, 0.0, 0.0):
        assert (x, y) == (80, 60)


def test_inverse_square_falloff_on_a_frontal_lambertian_wall():
    camera = PinholeCamera(33, 25, 24.0, 24.0)
    light = OnboardLight(offset_m=(0.0, 0.0, 0.0))
    near = _render(_wall_scene(FLAT_MATTE, 1.5), light, _pose_looking_x(), camera)[1]
    far = _render(_wall_scene(FLAT_MATTE, 3.0), light, _pose_looking_x(), camera)[1]
    c = (12, 16)
    ratio = near[c] / far[c]
    assert np.allclose(ratio, 4.0, rtol=0.01)
    # Away from the centre the ratio still holds where both see the same angles
    # (a pixel sees the same direction at both distances, so cos terms cancel).
    assert np.allclose(near[5, 5] / far[5, 5], 4.0, rtol=0.02)


def test_flash_is_linear_in_led_intensity_and_ambient_ignores_the_led():
    scenario = build_scenario("darklab", 0)
    camera = PinholeCamera.scaled(32, 24)
    pose = scenario.trajectory().matrices[40]
    a1, s1 = _render(scenario.scene, OnboardLight(intensity_cd=500.0), pose, camera)
    a2, s2 = _render(scenario.scene, OnboardLight(intensity_cd=1000.0), pose, camera)
    assert np.array_equal(a1, a2)
    np.testing.assert_allclose(s2, 2.0 * s1, rtol=1e-5, atol=1e-9)


def test_cone_profile_is_smooth_and_covers_about_120_degrees():
    light = OnboardLight()
    angles = np.radians(np.arange(0, 91))
    p = light.profile(np.cos(angles))
    assert p[0] == pytest.approx(1.0)
    assert np.all(np.diff(p) <= 1e-9)            # falls monotonically
    half = np.degrees(angles[np.argmin(np.abs(p - 0.5))])
    assert 45 <= half <= 65                       # half power near 60 degrees (120 deg cone)
    assert p[75] == 0.0


def test_ray_cast_matches_brute_force_intersection():
    scenario = build_scenario("office_loop", 1)
    scene, camera = scenario.scene, PinholeCamera.scaled(40, 30)
    for pose in scenario.trajectory().matrices[::60]:
        rotation, origin = pose[:3, :3], pose[:3, 3]
        rays = camera.rays() @ rotation.T
        hit, depth = cast(scene, camera, rays, rotation, origin)
        best = np.full(hit.shape, np.inf)
        brute = np.full(hit.shape, -1)
        for qi, q in enumerate(scene.quads):
            if q.facing * (origin[q.axis] - q.coord) <= 0:
                continue
            ua, va = PLANE_AXES[q.axis]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (q.coord - origin[q.axis]) / rays[..., q.axis]
                u = origin[ua] + t * rays[..., ua]
                v = origin[va] + t * rays[..., va]
                ok = (t > 0.02) & (u >= q.lo[0]) & (u <= q.hi[0]) & (v >= q.lo[1]) & (v <= q.hi[1])
            closer = ok & (t < best)
            best[closer], brute[closer] = t[closer], qi
        assert (brute >= 0).all(), "closed scenes: every ray hits a surface"
        np.testing.assert_allclose(depth, best, rtol=1e-9)
        same = hit == brute
        # ties (coplanar touching quads) may pick either; depths agree anyway
        assert same.mean() > 0.99
        assert len(screen_boxes(scene, camera, rotation, origin)) < len(scene.quads)


def test_scenarios_render_finite_nonnegative_images():
    from lightning_pipe.sim.scenarios import scenario_names

    camera = PinholeCamera.scaled(32, 24)
    for name in scenario_names():
        scenario = build_scenario(name, 0)
        renderer = Renderer(scenario.scene, camera)
        trajectory = scenario.trajectory()
        for pose in trajectory.matrices[[0, len(trajectory) // 2, -1]]:
            for ambient, flash in render_views(renderer, pose, stereo=True):
                assert ambient.shape == flash.shape == (24, 32, 3)
                assert np.isfinite(ambient).all() and np.isfinite(flash).all(), name
                assert ambient.min() >= 0 and flash.min() >= 0, name
                assert flash.max() > 0, name
