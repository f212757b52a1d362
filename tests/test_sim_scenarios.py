"""Scenario registry: paths at walking speed and 10 Hz, scenes that challenge both fixed
levels, the fixed exposure, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.imaging import LUMA
from lightning_pipe.sim.motion import PathSpec, Stop, chaikin, pose7_to_matrix, walk
from lightning_pipe.sim.raycast import PinholeCamera
from lightning_pipe.sim.render import EXPOSURE_PER_NIT, Renderer, render_views
from lightning_pipe.sim.scenarios import build_scenario, scenario_names

NAMES = scenario_names()


def test_registry_has_at_least_seven_distinct_scenarios():
    assert len(NAMES) >= 7
    assert {"darklab", "corridor_window", "metal_door_entry", "tunnel_in", "office_loop",
            "kitchen_loop", "dark_hall"} <= set(NAMES)
    with pytest.raises(KeyError):
        build_scenario("atlantis")


@pytest.mark.parametrize("name", NAMES)
def test_trajectory_walks_at_walking_speed_at_10hz(name):
    scenario = build_scenario(name, 0)
    traj = scenario.trajectory()
    assert 150 <= len(traj) <= 250 + 70 * len(scenario.path.stops)
    assert 15.0 <= traj.length_m <= 25.0
    assert np.all(np.diff(traj.stamps_ns) == 100_000_000)
    speed = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1) / 0.1
    assert speed.max() <= 1.25
    # Walking speed everywhere except while braking for, and standing at, a stop.
    halted = speed < 0.45
    assert halted.sum() <= sum(10 * stop.duration_s + 25 for stop in scenario.path.stops)
    assert traj.positions[:, 2].min() >= 0.6 and traj.positions[:, 2].max() <= 1.0
    # Camera-to-world in the optical frame: z forward, nearly horizontal; y down.
    forward, down = traj.matrices[:, :3, 2], traj.matrices[:, :3, 1]
    assert np.abs(forward[:, 2]).max() < np.sin(np.radians(8))
    assert (down[:, 2] < -0.95).all()
    np.testing.assert_allclose(np.linalg.norm(traj.pose7[:, 3:], axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(pose7_to_matrix(traj.pose7[17]), traj.matrices[17], atol=1e-9)
    # Yaw changes smoothly (no jumps between frames).
    yaw = np.unwrap(np.arctan2(forward[:, 1], forward[:, 0]))
    assert np.abs(np.diff(yaw)).max() < np.radians(12)
    assert np.abs(yaw[-1] - yaw[0]) > np.radians(60) or name in ("tunnel_in",)  # it turns
    for p in traj.positions:
        assert scenario.scene.inside_free_space(p, clearance=0.25), (name, p)


def test_chaikin_keeps_ends_and_stays_inside_the_polygon():
    pts = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])
    smooth = chaikin(pts, 4)
    np.testing.assert_allclose(smooth[[0, -1]], pts[[0, -1]])
    assert smooth[:, 0].max() <= 4.0 and smooth[:, 1].min() >= 0.0


def test_walk_is_deterministic_and_validates():
    spec = PathSpec(((0.0, 0.0), (3.0, 0.0), (3.0, 3.0)))
    a = walk(spec, np.random.default_rng(5))
    b = walk(spec, np.random.default_rng(5))
    np.testing.assert_array_equal(a.matrices, b.matrices)
    with pytest.raises(ValueError):
        PathSpec(((0.0, 0.0),))
    with pytest.raises(ValueError):
        PathSpec(((0.0, 0.0), (1.0, 0.0)), cruise_mps=2.0)


def test_an_inspection_stop_halts_faces_the_target_and_walks_on():
    stop = Stop(at=(3.0, 0.0), look_at=(3.0, -2.0), hold_s=3.0, turn_s=1.0, brake_m=0.3)
    plain = PathSpec(((0.0, 0.0), (6.0, 0.0), (6.0, 4.0)))
    stopping = PathSpec(plain.waypoints, stops=(stop,))
    a, b = walk(plain, np.random.default_rng(1)), walk(stopping, np.random.default_rng(1))
    speed = np.linalg.norm(np.diff(b.positions[:, :2], axis=0), axis=1) / 0.1
    still = np.flatnonzero(speed < 1e-6)
    # It stands still for the whole stop (turns and hold), in one stretch, at the stop.
    assert len(still) >= 10 * stop.duration_s - 2 and np.all(np.diff(still) == 1)
    np.testing.assert_allclose(b.positions[still, :2], [[3.0, 0.0]] * len(still), atol=0.02)
    # Halfway through the hold it faces the target (-y) and neither bobs nor sways.
    mid = still[len(still) // 2]
    forward = b.matrices[mid, :3, 2]
    assert np.degrees(np.arccos(-forward[1] / np.linalg.norm(forward[:2]))) < 1.0
    np.testing.assert_allclose(b.positions[still[15:-15], 2], stopping.height_m, atol=1e-6)
    # It walks on afterwards and covers the same path, one stop's time later.
    def floor_length(t):  # the gait's vertical bob goes on while braking: compare on the floor
        return np.linalg.norm(np.diff(t.positions[:, :2], axis=0), axis=1).sum()
    assert abs(floor_length(a) - floor_length(b)) < 0.1  # the last 10 Hz sample differs
    assert len(a) + 10 * stop.duration_s <= len(b) <= len(a) + 10 * stop.duration_s + 15
    yaw = np.unwrap(np.arctan2(b.matrices[:, 1, 2], b.matrices[:, 0, 2]))
    assert np.abs(np.diff(yaw)).max() < np.radians(16)
    with pytest.raises(ValueError):
        Stop(at=(0.0, 0.0), look_at=(1.0, 0.0), hold_s=-1.0)


@settings(max_examples=40, deadline=None)
@given(where=st.floats(1.0, 5.0), hold=st.floats(0.0, 4.0), turn=st.floats(0.3, 2.0),
       bearing=st.floats(-3.0, 3.0))
def test_any_stop_stands_still_for_its_duration_where_it_was_put(where, hold, turn, bearing):
    stop = Stop(at=(where, 0.0), look_at=(where + np.cos(bearing), np.sin(bearing)),
                hold_s=hold, turn_s=turn, brake_m=0.3)
    traj = walk(PathSpec(((0.0, 0.0), (6.0, 0.0)), stops=(stop,)), np.random.default_rng(0))
    still = np.flatnonzero(np.linalg.norm(np.diff(traj.positions[:, :2], axis=0), axis=1) < 1e-9)
    # One stretch of standing at the stop, as long as the stop (to a frame either side).
    assert abs(len(still) - 10 * stop.duration_s) <= 2 and np.all(np.diff(still) == 1)
    np.testing.assert_allclose(traj.positions[still, :2], [[where, 0.0]] * len(still), atol=0.01)
    # Never a jump in heading, whatever the target's bearing.
    yaw = np.unwrap(np.arctan2(traj.matrices[:, 1, 2], traj.matrices[:, 0, 2]))
    assert np.abs(np.diff(yaw)).max() <= np.pi / 2 * 0.1 / turn * abs(bearing) + np.radians(2)


# walk() of ce9cc63, the last commit before stops existed, on the path below with
# default_rng(3): frame -> (camera position, view direction), printed to full precision.
BEFORE_STOPS = {
    0: ([0.0, 0.0, 0.8041003839872322],
        [0.9975844687155542, 0.02603297692997855, -0.0644011792568182]),
    30: ([2.3415065009545017, 0.01194878024646997, 0.7947340256672698],
         [0.9919185648227141, 0.10111989407878914, -0.07663111496997509]),
    61: ([3.882205443106631, 0.8599622469899193, 0.7934017515690396],
         [0.3937000890025732, 0.9158921401834662, -0.07836981223351179]),
    91: ([4.0, 2.984901761819481, 0.7936588129533508],
         [0.005403415715043767, 0.9969360276829744, -0.07803435016902568]),
}


def test_stops_leave_a_path_without_stops_unchanged():
    # The gait model of stop-free paths is what it was before stops existed (ce9cc63's walk,
    # recorded above), and an explicit empty tuple of stops is the same as none.
    spec = PathSpec(((0.0, 0.0), (4.0, 0.0), (4.0, 3.0)))
    with_none = PathSpec(spec.waypoints, stops=())
    traj = walk(spec, np.random.default_rng(3))
    np.testing.assert_array_equal(traj.matrices, walk(with_none, np.random.default_rng(3)).matrices)
    assert len(traj) == 92
    for frame, (position, forward) in BEFORE_STOPS.items():
        np.testing.assert_allclose(traj.positions[frame], position, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(traj.matrices[frame, :3, 2], forward, rtol=1e-12, atol=1e-12)


def test_same_seed_same_scene_and_path():
    a, b = build_scenario("office_loop", 2), build_scenario("office_loop", 2)
    assert a.scene.quads == b.scene.quads and a.scene.lights == b.scene.lights
    np.testing.assert_array_equal(a.trajectory().pose7, b.trajectory().pose7)
    c = build_scenario("office_loop", 3)
    assert not np.allclose(a.trajectory().pose7[50], c.trajectory().pose7[50])


@pytest.fixture(scope="module")
def frames_by_scenario():
    camera = PinholeCamera.scaled(48, 36)
    out = {}
    for name in NAMES:
        scenario = build_scenario(name, 0)
        renderer = Renderer(scenario.scene, camera)
        trajectory = scenario.trajectory()
        xy = trajectory.positions[:, :2]
        moving = np.r_[np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-6, True]
        rows = []
        for pose, walking in zip(trajectory.matrices[::6], moving[::6], strict=True):
            (ambient, flash), = render_views(renderer, pose, stereo=False)
            rows.append((ambient, flash, renderer.reflective_mask(renderer.surface_ids(pose)),
                         bool(walking)))
        out[name] = rows
    return out


def test_neither_fixed_level_is_always_right(frames_by_scenario):
    for name, rows in frames_by_scenario.items():
        starved = [(np.clip(a, 0, 1) @ LUMA < 0.02).mean() > 0.5 for a, _, _, _ in rows]
        blown = [((a + s >= 1).any(-1) & refl).mean() >= 0.005 for a, s, refl, _ in rows]
        assert any(starved), f"{name}: 0 % never starves"
        assert any(blown), f"{name}: 100 % never saturates a reflective surface"
        if name not in ("darklab", "dark_hall"):  # the two dark ones starve throughout
            assert not all(starved), f"{name}: 0 % always starves"


def test_fixed_exposure_is_neutral_on_average_at_half_power(frames_by_scenario):
    # Over the frames where the robot moves: an inspection stop repeats one view, a bright
    # glass display at 1.0 m, for ~40 frames (on purpose: too much light hurts there), which
    # would weigh that one place like 40. With the four stops counted, the mean is 0.24.
    means = [np.mean(np.clip(a + 0.5 * s, 0, 1) @ LUMA)
             for rows in frames_by_scenario.values() for a, s, _, walking in rows if walking]
    assert 0.14 <= np.mean(means) <= 0.23  # 0.18 at the calibration resolution (0.19 here)
    assert EXPOSURE_PER_NIT > 0


def test_exposure_calibration_finds_the_neutral_gain():
    from lightning_pipe.sim.exposure import calibrate_exposure, radiance_frames

    camera = PinholeCamera.scaled(24, 18)
    gain = calibrate_exposure(["darklab", "kitchen_loop"], stride=40, camera=camera)
    frames = radiance_frames(["darklab", "kitchen_loop"], 0.5, 40, camera)
    mean = np.mean([np.mean(np.clip(f * gain, 0, 1) @ LUMA) for f in frames])
    assert mean == pytest.approx(0.18, abs=1e-3)
    brighter = calibrate_exposure(["darklab", "kitchen_loop"], stride=40, camera=camera,
                                  target=0.3)
    assert brighter > gain


def _glass_in_view(scenario, pose: np.ndarray) -> tuple[float, float]:
    """Share of the view on a glass-fronted display, and the camera's distance to the
    plane of the display at the centre of the view (inf where the centre is not glass)."""
    camera = PinholeCamera.scaled(48, 36)
    ids = Renderer(scenario.scene, camera).surface_ids(pose)
    glass = np.array([q.material.startswith("glass_") for q in scenario.scene.quads] + [False])
    centre = ids[ids.shape[0] // 2, ids.shape[1] // 2]
    if not glass[centre]:
        return float(glass[ids].mean()), float("inf")
    quad = scenario.scene.quads[centre]
    return float(glass[ids].mean()), float(abs((pose[:3, 3] - quad.centre) @ quad.normal))


# The scenarios whose path has an inspection stop: the mid-path glass displays.
STOPPING = ("darklab", "office_loop", "kitchen_loop", "dark_hall")


def test_the_scenarios_with_an_inspection_stop_are_the_mid_path_displays():
    assert tuple(name for name in NAMES if build_scenario(name, 0).path.stops) == STOPPING


@pytest.mark.parametrize("name", STOPPING)
@pytest.mark.parametrize("seed", [0, 15])
def test_every_inspection_stop_faces_its_glass_display_from_about_one_metre(name, seed):
    # The rule of the world: a glass display in the middle of a path is inspected by
    # standing 3 s in front of it at 1.0 m (the distance chosen on darklab alone). The stops
    # are approached on a seeded, jittered path, so the robot stands 0.2-0.5 m from
    # `stop.at` and 0.84-1.04 m from the glass at seeds 0 and 15 (0.94-1.00 m at the
    # config's seeds). Displays that end a path have no stop: the pre-registered trial of
    # one (docs/preregistered/end-of-path-stops.md) failed its decision rule.
    scenario = build_scenario(name, seed)
    assert scenario.path.stops, f"{name} has no inspection stop"
    trajectory = scenario.trajectory()
    xy = trajectory.positions[:, :2]
    still = np.flatnonzero(np.linalg.norm(np.diff(xy, axis=0), axis=1) < 1e-6)
    for stop in scenario.path.stops:
        away = np.linalg.norm(xy[still] - np.asarray(stop.at), axis=1)
        near = still[away <= away.min() + 0.01]  # the frames standing at this stop
        share, distance = _glass_in_view(scenario, trajectory.matrices[near[len(near) // 2]])
        assert share > 0.3 and 0.8 <= distance <= 1.2, (name, stop, share, distance)
