"""Named, seeded scenarios: a building (rooms, furniture, lights) and a robot path.

Each scenario is built so that neither fixed light level is always right: stretches
dark enough that 0 % starves the features, and reflective surfaces (whiteboard, metal
door, glazed tiles, laminated posters) or bright daylight areas passed close enough that
100 % blows them out. The seed varies details (poster photos, lamp output within +-15 %,
waypoints by a few centimetres, walking speed within +-8 %) while keeping the character;
seed 0 is the canonical version. Same name and seed give the same scene and path.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lightning_pipe.sim.materials import GLASS_PHOTOS, LIBRARY, POSTER_PHOTOS
from lightning_pipe.sim.motion import PathSpec, Stop, Trajectory, walk
from lightning_pipe.sim.scene import Opening, PointLight, Scene, SceneBuilder

TUNGSTEN_K, WARM_LED_K, NEUTRAL_K, DAYLIGHT_K = 2700.0, 3200.0, 4000.0, 6500.0


@dataclass(frozen=True)
class Scenario:
    """A built scenario: its scene, its path and how it stresses the light controller."""

    name: str
    seed: int
    description: str
    scene: Scene
    path: PathSpec

    def trajectory(self) -> Trajectory:
        """The robot's 10 Hz camera trajectory (deterministic in name and seed)."""
        return walk(self.path, _rng(self.name, self.seed, "gait"))


class _Design:
    """Builder state shared by the scenario functions: the scene builder plus the seeded
    variations (lamp output, poster choice, waypoint jitter)."""

    def __init__(self, name: str, seed: int):
        self.b = SceneBuilder(name)
        self.b.add_materials(LIBRARY)
        self.rng = _rng(name, seed, "layout")
        self._posters = list(self.rng.permutation(POSTER_PHOTOS))
        self._glass = list(self.rng.permutation(GLASS_PHOTOS))

    def lamp_factor(self) -> float:
        return float(self.rng.uniform(0.85, 1.15))

    def poster(self, glossy: bool = False, glass: bool = False) -> str:
        """The next poster photo (cycled in a seeded order); ``glass``: a glass-fronted print."""
        if glass:
            photo = self._glass.pop(0)
            self._glass.append(photo)
            return f"glass_{photo}"
        photo = self._posters.pop(0)
        self._posters.append(photo)
        return f"{'glossy' if glossy else 'poster'}_{photo}"

    def path(self, waypoints: list[tuple[float, float]], stops: tuple[Stop, ...] = (),
             **gait: float) -> PathSpec:
        """The path through jittered ``waypoints``; ``stops`` stay where they are put (a
        stop halts at the path point nearest its ``at``, wherever the jitter moved it)."""
        pts = np.asarray(waypoints, dtype=np.float64)
        pts[1:-1] += self.rng.normal(0.0, 0.05, size=pts[1:-1].shape)
        cruise = gait.pop("cruise_mps", 1.0) * float(self.rng.uniform(0.92, 1.08))
        return PathSpec(tuple(map(tuple, pts)), cruise_mps=cruise, stops=stops, **gait)

    def lamp(self, x: float, y: float, height: float, cd: float, cct: float,
             zones: list[str], size: float = 0.6, on: bool = True) -> None:
        if on:
            self.b.ceiling_lamp(x, y, height, cd * self.lamp_factor(), cct, zones, size)
        else:
            self.b.ceiling_lamp(x, y, height, 0.0, cct, zones, size, panel_nits=0.0)

    def window(self, side: str, room_x: tuple[float, float], room_y: tuple[float, float],
               centre: float, width: float, bottom: float, top: float, zones: list[str],
               material: str = "window_daylight", nits: float = 200.0,
               cct: float = DAYLIGHT_K) -> Opening:
        """An emissive opening and the daylight it throws into ``zones``."""
        axis_pos = {"x0": (0, room_x[0], (1, 0, 0)), "x1": (0, room_x[1], (-1, 0, 0)),
                    "y0": (1, room_y[0], (0, 1, 0)), "y1": (1, room_y[1], (0, -1, 0))}
        axis, coord, normal = axis_pos[side]
        nits *= self.lamp_factor()
        template = self.b.materials[material]
        material = f"{material}@{nits:.0f}"
        self.b.materials[material] = dataclasses.replace(template, name=material,
                                                         emission_nits=nits,
                                                         emission_cct_k=cct)
        centre3 = [0.0, 0.0, (bottom + top) / 2]
        centre3[axis] = coord + 0.05 * normal[axis]
        centre3[1 - axis] = centre
        self.b.window_light(tuple(centre3), normal, width * (top - bottom), nits, cct, zones)
        return Opening(side, centre, width, bottom, top, material)


def _rng(name: str, seed: int, purpose: str) -> np.random.Generator:
    return np.random.default_rng([zlib.crc32(f"{name}/{purpose}".encode()), int(seed)])


# --------------------------------------------------------------------------- scenarios
def inspection_stop(at: tuple[float, float], look_at: tuple[float, float]) -> Stop:
    """The inspection stop every mid-path glass display gets: 3 s facing it from 1.0 m.

    The distance was chosen on the training sequence darklab alone, from rendered frames
    at the stop (``bench/inspection_stop.py``): at 0.8 m even 50 % clips 77 % of the view and
    loses stereo tracking, at 1.2 m 100 % keeps about 220 ORB keypoints; at 1.0 m 100 % keeps
    about 40 and 50 % about 270 (docs/oracle.md, "Inspection stops"). Other sequences get the same distance by
    geometry, without looking at their results."""
    return Stop(at=at, look_at=look_at, hold_s=3.0, turn_s=1.2, brake_m=0.3)


def _darklab(d: _Design) -> tuple[str, PathSpec]:
    b = d.b
    room = ((0.0, 9.0), (0.0, 7.0))
    b.room("lab", *room, 3.0, "paint_grey", "terrazzo", "ceiling_panels", fill_lux=1.2,
           openings=[Opening("x0", 5.6, 1.0, 0.0, 2.1, "wood_door")])
    for x, y in ((2.2, 2.0), (6.8, 2.0), (2.2, 5.2), (6.8, 5.2)):
        d.lamp(x, y, 3.0, 0.0, NEUTRAL_K, ["lab"], on=False)   # lab lights switched off
    b.panel("y1", *room, 4.6, 2.4, 0.7, 1.9, "whiteboard")
    b.panel("x1", *room, 1.5, 2.4, 0.2, 2.2, d.poster(glass=True))   # glass display case
    b.panel("x1", *room, 3.4, 0.8, 1.0, 1.8, "calibration_board")
    b.panel("x1", *room, 5.4, 1.0, 0.8, 1.8, d.poster(glossy=True))
    b.panel("x0", *room, 1.6, 0.9, 0.9, 1.9, d.poster())
    b.panel("y0", *room, 7.0, 1.0, 1.0, 2.0, d.poster())
    b.panel("y0", *room, 1.5, 0.9, 0.9, 1.8, d.poster())
    b.panel("y1", *room, 7.6, 0.8, 0.9, 1.8, d.poster())
    # Island bench with clutter, a shelf, a desk with a glowing monitor, a corner bench.
    b.box((2.2, 6.2), (2.6, 3.4), (0.0, 0.92), "lacquer_cabinet", top="wood")
    b.box((2.5, 2.9), (2.8, 3.2), (0.92, 1.25), "crate")
    b.box((4.8, 5.4), (2.7, 3.1), (0.92, 1.35), "steel_appliance")
    b.box((3.0, 5.0), (0.0, 0.45), (0.0, 1.8), "wood")
    b.box((0.0, 0.7), (2.8, 4.2), (0.0, 0.75), "wood")
    b.quad(0, 0.45, (3.2, 0.8), (3.8, 1.15), +1, "monitor_glow")
    b.lights.append(_glow((0.5, 3.5, 0.98), (1.0, 0.0, 0.0), 0.6 * 0.35 * 120.0, ["lab"]))
    b.box((7.9, 9.0), (0.0, 0.7), (0.0, 0.9), "wood")
    b.lights.append(_spot((8.4, 0.4, 1.5), 35.0 * d.lamp_factor(), TUNGSTEN_K, ["lab"]))
    path = d.path([(0.9, 1.4), (7.0, 1.4), (8.17, 1.4), (8.0, 2.3), (7.7, 4.3), (5.2, 4.4), (4.6, 6.1),
                   (2.0, 6.0), (1.3, 4.8), (1.4, 1.9)], height_m=0.9,
                  stops=(inspection_stop(at=(8.17, 1.4), look_at=(9.0, 1.5)),))
    return ("Dark lab, lights off: only a monitor glow and a desk lamp. 0 % starves "
            "features almost everywhere; the robot stops 3 s facing the glass display case "
            "from 1.0 m, and it, the glossy whiteboard (~1 m) and a laminated poster blow "
            "out at 100 %."), path


def _corridor_window(d: _Design) -> tuple[str, PathSpec]:
    b = d.b
    corr = ((0.0, 20.0), (0.0, 2.2))
    end = ((20.0, 24.0), (0.0, 2.2))
    office = ((20.5, 25.0), (2.2, 7.0))
    b.room("corridor", *corr, 2.7, "paint_beige", "floor_tiles", "ceiling_panels",
           fill_lux=1.5, open_sides=["x1"],
           openings=[Opening("y0", 5.0, 0.9, 0.0, 2.1, "wood_door"),
                     Opening("y1", 9.0, 0.9, 0.0, 2.1, "wood_door"),
                     Opening("y0", 13.0, 0.9, 0.0, 2.1, "wood_door"),
                     Opening("y1", 16.5, 0.9, 0.0, 2.1, "wood_door")])
    win_end = d.window("x1", *end, 1.1, 1.8, 0.8, 2.3, ["end", "corridor"])
    b.room("end", *end, 2.7, "paint_white", "floor_tiles", "ceiling_panels", fill_lux=10,
           fill_cct_k=6000, open_sides=["x0"],
           openings=[win_end, Opening("y1", 22.0, 1.4, 0.0, 2.2)])
    win_office = d.window("x1", *office, 4.6, 2.4, 0.9, 2.3, ["office"])
    b.room("office", *office, 2.7, "paint_white", "carpet", "ceiling_panels", fill_lux=12,
           fill_cct_k=6000, openings=[Opening("y0", 22.0, 1.4, 0.0, 2.2), win_office])
    for x, on in ((2.0, True), (6.0, False), (10.0, True), (14.0, False), (18.0, True)):
        d.lamp(x, 1.1, 2.7, 18.0, NEUTRAL_K, ["corridor"], size=0.5, on=on)
    for x, side in ((3.2, "y1"), (7.0, "y0"), (11.2, "y1"), (15.0, "y0")):
        b.panel(side, *corr, x, 1.0, 0.8, 1.7, d.poster())
    b.panel("y1", *corr, 19.0, 0.8, 0.9, 1.8, d.poster(glossy=True))
    b.box((12.0, 12.25), (0.0, 0.6), (0.15, 0.8), "pipe_metal")   # radiator
    b.box((8.0, 9.2), (0.0, 0.45), (0.0, 0.85), "wood")            # bench
    b.panel("y1", *office, 22.2, 2.4, 0.3, 2.2, d.poster(glass=True))  # glass notice board
    b.panel("x0", *office, 4.8, 0.9, 0.9, 1.8, d.poster(glossy=True))
    b.box((23.2, 24.8), (5.4, 6.9), (0.0, 0.75), "wood")           # desk
    path = d.path([(2.6, 1.1), (9.0, 1.25), (15.0, 0.95), (21.4, 1.1), (22.0, 3.6),
                   (22.2, 5.9)], cruise_mps=1.05, height_m=0.85)
    return ("Dim corridor (sparse, half of them off) walking towards a bright window, "
            "then left into a daylight office ending ~1.1 m before a glass-fronted notice board: "
            "0 % starves the first half, 100 % blows out the bright end and the board."), path


def _metal_door_entry(d: _Design) -> tuple[str, PathSpec]:
    b = d.b
    entry = ((0.0, 6.0), (0.0, 5.0))
    corr = ((6.0, 16.0), (0.0, 2.0))
    wing = ((14.0, 16.0), (2.0, 8.0))
    street = d.window("x0", *entry, 2.5, 1.4, 0.0, 2.3, ["entry"], "doorway_daylight",
                      nits=150.0, cct=6000.0)
    b.room("entry", *entry, 3.2, "brick_wall", "terrazzo", "ceiling_panels", fill_lux=10,
           fill_cct_k=3000, openings=[Opening("x1", 1.0, 1.4, 0.0, 2.4), street])
    b.panel("x1", *entry, 3.6, 1.0, 0.0, 2.1, "metal_door", standoff=0.02)
    b.panel("y1", *entry, 3.0, 1.0, 0.9, 1.9, d.poster())
    b.panel("y0", *entry, 3.8, 0.9, 0.9, 1.8, d.poster(glossy=True))
    d.lamp(1.5, 2.5, 3.2, 80.0, 3000.0, ["entry"], size=0.4)
    d.lamp(4.5, 2.5, 3.2, 80.0, 3000.0, ["entry"], size=0.4)
    b.room("corridor", *corr, 2.7, "paint_grey", "concrete_floor", "ceiling_panels",
           fill_lux=1.0,
           openings=[Opening("x0", 1.0, 1.4, 0.0, 2.4), Opening("y1", 15.0, 2.0, 0.0, 2.7)])
    b.room("wing", *wing, 2.7, "paint_grey", "concrete_floor", "ceiling_panels", fill_lux=0.8,
           open_sides=["y0"])
    d.lamp(9.0, 1.0, 2.7, 14.0, NEUTRAL_K, ["corridor"], size=0.5)
    d.lamp(12.5, 1.0, 2.7, 0.0, NEUTRAL_K, ["corridor"], size=0.5, on=False)
    d.lamp(15.0, 6.0, 2.7, 12.0, NEUTRAL_K, ["wing"], size=0.5)
    for x, side in ((8.0, "y1"), (11.0, "y0"), (13.0, "y1")):
        b.panel(side, *corr, x, 0.9, 0.85, 1.7, d.poster())
    b.panel("y1", *wing, 15.0, 1.2, 0.0, 2.1, "metal_door", standoff=0.02)
    b.panel("x0", *wing, 4.5, 0.8, 0.9, 1.7, d.poster())
    # Notices where the path turns. Without them the turn into the corridor and the one into
    # the wing face bare paint, and stereo ORB-SLAM3 lost both at every light level, real
    # captures and relit frames alike (bench/light_independent_loss.py): no schedule could
    # win there, and one alignment over the two maps that followed cost 4 m of WRMSE.
    b.panel("y0", *corr, 6.9, 0.9, 0.85, 1.7, d.poster())
    b.panel("x1", *corr, 1.0, 0.9, 0.85, 1.7, d.poster())
    b.panel("x1", *wing, 3.4, 0.9, 0.85, 1.7, d.poster())
    b.box((0.3, 1.3), (4.3, 4.8), (0.0, 0.5), "wood")               # bench
    path = d.path([(1.0, 3.6), (4.9, 3.6), (5.0, 1.0), (9.0, 1.0), (15.0, 1.0),
                   (15.0, 6.6)], height_m=0.9)
    return ("Lit entry hall, frontal approach to a brushed-metal door (~1 m), then right "
            "into a dim corridor and left into a darker wing that ends at another metal "
            "door: 100 % blows out the doors, 0 % starves the corridor."), path


def _tunnel_in(d: _Design) -> tuple[str, PathSpec]:
    b = d.b
    atrium = ((0.0, 8.0), (0.0, 8.0))
    tunnel = ((8.0, 22.0), (3.0, 5.2))
    w1 = d.window("y0", *atrium, 2.0, 2.4, 0.9, 3.6, ["atrium"], nits=150.0)
    w2 = d.window("y0", *atrium, 5.6, 2.4, 0.9, 3.6, ["atrium"], nits=150.0)
    w3 = d.window("x0", *atrium, 6.0, 2.0, 1.0, 3.4, ["atrium"], nits=150.0)
    b.room("atrium", *atrium, 4.5, "paint_white", "polished_concrete", "ceiling_concrete",
           fill_lux=15, fill_cct_k=6000,
           openings=[w1, w2, w3, Opening("x1", 4.1, 2.2, 0.0, 2.6)])
    b.room("tunnel", *tunnel, 2.6, "concrete_wall", "concrete_floor", "ceiling_concrete",
           fill_lux=0.4, open_sides=["x0"])
    b.lights.append(_spot((20.5, 4.1, 2.5), 8.0 * d.lamp_factor(), TUNGSTEN_K, ["tunnel"]))
    b.box((8.0, 22.0), (4.95, 5.15), (2.05, 2.25), "pipe_metal")
    b.box((8.0, 22.0), (4.95, 5.1), (1.6, 1.72), "pipe_metal")
    for x, side, glossy in ((11.0, "y0", False), (14.5, "y1", True), (18.0, "y0", False)):
        b.panel(side, *tunnel, x, 0.8, 0.8, 1.6, d.poster(glossy))
    b.panel("x1", *tunnel, 4.1, 2.0, 0.2, 2.3, d.poster(glass=True))  # glass display case
    b.box((2.0, 3.0), (2.6, 3.2), (0.0, 1.1), "lacquer_cabinet", top="glazed_tiles")  # display
    b.panel("y1", *atrium, 3.0, 1.2, 1.0, 2.2, d.poster(glossy=True))
    b.panel("y1", *atrium, 6.0, 1.0, 1.0, 2.0, d.poster())
    b.box((0.4, 1.2), (6.6, 7.6), (0.0, 0.5), "grass_mat", top="grass_mat")  # planter
    b.box((6.2, 7.6), (0.3, 0.8), (0.0, 0.45), "wood")                      # bench
    path = d.path([(1.4, 1.6), (3.0, 1.7), (4.8, 3.0), (6.5, 4.1), (12.0, 4.0), (16.0, 4.2),
                   (20.9, 4.1)], height_m=0.8)
    return ("Bright daylight atrium (glossy floor, a glazed display case passed at ~0.7 m) "
            "into a dark service tunnel with one dim lamp, ending ~1.1 m before a glass display "
            "case: 100 % saturates the atrium and the case, 0 % leaves the tunnel black."), path


def _office_loop(d: _Design) -> tuple[str, PathSpec]:
    b = d.b
    office = ((0.0, 12.0), (0.0, 9.0))
    w1 = d.window("x1", *office, 2.5, 2.2, 0.9, 2.3, ["east"], nits=150.0)
    w2 = d.window("x1", *office, 6.5, 2.2, 0.9, 2.3, ["east"], nits=150.0)
    # One open-plan room as two zones: the lamps and windows light only the east half
    # (the west half's lamps are off and it is ~6 m or more from the windows).
    b.room("west", (0.0, 6.0), office[1], 2.8, "paint_white", "carpet", "ceiling_panels",
           fill_lux=1.5, fill_cct_k=5000, open_sides=["x1"])
    b.room("east", (6.0, 12.0), office[1], 2.8, "paint_white", "carpet", "ceiling_panels",
           fill_lux=6, fill_cct_k=5000, open_sides=["x0"], openings=[w1, w2])
    for x in (3.0, 6.0, 9.0):
        for y in (2.0, 7.0):
            d.lamp(x, y, 2.8, 110.0, WARM_LED_K, ["east"], on=x > 7)
    b.panel("y0", *office, 2.2, 2.0, 0.7, 1.9, "whiteboard")
    b.panel("x0", *office, 4.5, 0.9, 0.9, 1.8, d.poster())
    b.panel("x0", *office, 6.8, 2.4, 0.3, 2.2, d.poster(glass=True))  # glass display, dark half
    b.panel("y0", *office, 4.6, 0.9, 0.9, 1.8, d.poster())
    b.panel("y0", *office, 7.5, 0.9, 0.9, 1.8, d.poster(glossy=True))
    b.panel("y1", *office, 2.5, 0.9, 0.9, 1.8, d.poster())
    b.panel("y1", *office, 6.0, 1.2, 0.9, 1.9, "calibration_board")
    b.panel("y1", *office, 9.5, 0.9, 0.9, 1.8, d.poster(glossy=True))
    # Central desk cluster with partitions, corner desks, a cabinet.
    b.box((3.5, 8.5), (3.4, 5.6), (0.0, 0.74), "wood")
    b.box((3.5, 8.5), (4.45, 4.55), (0.74, 1.3), "partition")
    b.box((5.95, 6.05), (3.4, 5.6), (0.74, 1.3), "partition")
    b.box((4.0, 4.5), (3.6, 4.0), (0.74, 1.1), "crate")
    b.box((7.0, 7.6), (5.0, 5.4), (0.74, 1.05), "steel_appliance")
    b.box((10.6, 12.0), (7.4, 9.0), (0.0, 0.74), "wood")
    b.box((0.0, 1.2), (7.6, 9.0), (0.0, 1.9), "lacquer_cabinet")
    b.box((0.0, 0.6), (0.0, 1.6), (0.0, 1.2), "wood")
    path = d.path([(3.2, 2.0), (9.7, 2.1), (10.0, 6.7), (3.0, 6.8), (0.75, 6.8), (1.3, 5.5),
                   (1.9, 3.4), (2.2, 1.5)], height_m=0.85, cruise_mps=1.05,
                  stops=(inspection_stop(at=(0.75, 6.8), look_at=(0.0, 6.6)),))
    return ("Open office loop: the east half is lit by windows and lamps, the west half is "
            "dark (lamps off); four 90 degree turns: in the dark half the robot stops 3 s "
            "facing a glass-fronted display from 1.0 m and later faces a glossy whiteboard "
            "from ~1.5 m."), path


def _kitchen_loop(d: _Design) -> tuple[str, PathSpec]:
    b = d.b
    room = ((0.0, 8.0), (0.0, 6.0))
    win = d.window("y0", *room, 4.0, 2.0, 1.0, 2.2, ["kitchen"], nits=120.0, cct=5500.0)
    b.room("kitchen", *room, 2.7, "paint_white", "floor_tiles", "ceiling_panels",
           fill_lux=1.5, fill_cct_k=3500, openings=[win])
    d.lamp(3.2, 3.2, 2.7, 25.0, TUNGSTEN_K, ["kitchen"], size=0.35)
    # L-shaped counter (north and east walls), glazed backsplash, wall cabinets, fridge.
    b.box((0.3, 7.4), (5.4, 6.0), (0.0, 0.9), "kitchen_cabinet", top="wood")
    b.box((7.4, 8.0), (0.6, 6.0), (0.0, 0.9), "kitchen_cabinet", top="wood")
    b.panel("y1", *room, 3.85, 7.1, 0.9, 1.6, "glazed_tiles", standoff=0.005)
    b.panel("x1", *room, 3.3, 5.4, 0.9, 1.6, "glazed_tiles", standoff=0.005)
    b.box((0.3, 6.4), (5.65, 6.0), (1.6, 2.3), "kitchen_cabinet")
    b.box((0.0, 0.3), (4.4, 6.0), (0.0, 2.0), "steel_appliance")          # tall fridge
    b.box((3.0, 3.6), (5.38, 5.4), (0.15, 0.75), "steel_appliance")       # oven front
    b.box((2.6, 4.6), (2.4, 3.2), (0.0, 0.9), "wood", top="glazed_tiles")  # island
    b.box((3.4, 3.7), (2.6, 2.9), (0.9, 1.2), "crate")
    b.panel("x0", *room, 3.2, 0.8, 1.0, 1.8, d.poster())
    b.panel("x0", *room, 1.3, 1.8, 0.3, 2.2, d.poster(glass=True))  # glass-fronted cabinet
    b.panel("y0", *room, 1.4, 0.7, 1.0, 1.7, d.poster(glossy=True))
    b.panel("y0", *room, 6.6, 0.7, 1.0, 1.7, d.poster())
    path = d.path([(2.0, 1.3), (2.0, 4.2), (5.8, 4.3), (6.3, 2.2), (3.5, 1.2), (0.62, 1.3),
                   (1.0, 3.0), (1.7, 4.2)], height_m=0.95, cruise_mps=0.9,
                  stops=(inspection_stop(at=(0.62, 1.3), look_at=(0.0, 1.3)),))
    return ("Dim kitchen loop lit by a warm lamp and a dusk window: the robot faces the "
            "glazed backsplash and the wall cabinets at ~1.4 m, where 100 % blows out, stops "
            "3 s facing the glass-fronted cabinet from 1.0 m, and turns through darker "
            "corners where 0 % starves."), path


def _dark_hall(d: _Design) -> tuple[str, PathSpec]:
    b = d.b
    hall = ((0.0, 16.0), (0.0, 12.0))
    b.room("hall", *hall, 5.0, "concrete_wall", "polished_concrete", "ceiling_concrete",
           fill_lux=0.7, openings=[Opening("x1", 6.0, 3.0, 0.0, 3.5)])
    b.panel("x1", *hall, 6.0, 3.0, 0.0, 3.5, "metal_door", standoff=0.0)  # roller door
    b.quad(1, 11.98, (7.6, 2.6), (8.4, 2.9), -1, "exit_sign")
    b.lights.append(_glow((8.0, 11.9, 2.75), (0.0, -1.0, 0.0), 0.8 * 0.3 * 300.0, ["hall"]))
    b.lights.append(_spot((13.5, 9.5, 4.8), 30.0 * d.lamp_factor(), TUNGSTEN_K, ["hall"]))
    b.panel("y0", *hall, 5.0, 1.2, 1.0, 2.2, d.poster())
    b.panel("y0", *hall, 10.5, 1.0, 1.0, 2.0, d.poster(glossy=True))
    b.panel("y1", *hall, 3.5, 1.2, 1.0, 2.2, d.poster())
    b.panel("x0", *hall, 6.0, 1.5, 1.0, 2.4, "calibration_board")
    # Stacks of crates.
    for x, y, h in ((6.0, 5.0, 1.2), (7.3, 5.2, 0.8), (6.4, 6.3, 1.6), (12.8, 1.0, 1.0),
                    (1.0, 10.6, 1.4), (7.8, 6.6, 0.9)):
        b.box((x, x + 1.0), (y, y + 1.0), (0.0, h), "crate")
    b.box((13.8, 15.8), (10.8, 11.8), (0.0, 1.0), "steel_appliance")  # workbench
    b.box((9.4, 11.6), (11.5, 12.0), (0.0, 2.0), "steel_appliance")   # metal lockers
    b.quad(1, 11.49, (9.6, 0.3), (11.4, 1.9), -1, d.poster(glass=True))  # notice board on them
    b.panel("y1", *hall, 8.3, 0.8, 1.0, 1.9, d.poster(glossy=True))
    path = d.path([(2.5, 2.0), (8.0, 2.3), (12.0, 4.8), (10.5, 8.8), (10.5, 11.02), (9.0, 9.9),
                   (5.0, 9.3), (3.6, 7.4)], height_m=0.75, cruise_mps=1.1,
                  stops=(inspection_stop(at=(10.5, 11.02), look_at=(10.5, 11.49)),))
    return ("Large dark hall (5 m ceiling, 0.7 lux), lit by an exit sign and one high lamp: "
            "far walls stay dark even at 100 %; crates passed at 1-2 m, and a row of metal "
            "lockers that flares at full power, where the robot stops 3 s facing the glass "
            "notice board on them from 1.0 m."), path


def _spot(position: tuple[float, float, float], cd: float, cct: float,
          zones: list[str]) -> PointLight:
    """A downward lamp with a narrower beam (cos^2): desk lamps, a lone bulb."""
    return PointLight(position, cd, cct, tuple(zones), (0.0, 0.0, -1.0), 2.0, radius_m=0.08)


def _glow(position: tuple[float, float, float], normal: tuple[float, float, float], cd: float,
          zones: list[str]) -> PointLight:
    """The faint light a small emissive panel (monitor, exit sign) throws into a room."""
    return PointLight(position, cd, 6500.0, tuple(zones), normal, 1.0, radius_m=0.2)


SCENARIOS: dict[str, Callable[[_Design], tuple[str, PathSpec]]] = {
    "darklab": _darklab,
    "corridor_window": _corridor_window,
    "metal_door_entry": _metal_door_entry,
    "tunnel_in": _tunnel_in,
    "office_loop": _office_loop,
    "kitchen_loop": _kitchen_loop,
    "dark_hall": _dark_hall,
}


def scenario_names() -> tuple[str, ...]:
    return tuple(SCENARIOS)


def build_scenario(name: str, seed: int = 0) -> Scenario:
    """The scenario ``name`` built with ``seed`` (KeyError for an unknown name)."""
    if name not in SCENARIOS:
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}")
    design = _Design(name, seed)
    description, path = SCENARIOS[name](design)
    return Scenario(name, int(seed), description, design.b.build(), path)
