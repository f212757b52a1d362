# SPDX-License-Identifier: GPL-3.0-or-later
"""Procedural still scenes for CLID's training data, and the balance of their light.

Why a generator of its own: trained on viewpoints of the seven scenario buildings, CLID
learned the buildings' typical light ("a dark image has little ambient") instead of the
physics, and those buildings include the ones its evaluation sequences and online runs
are recorded in (leakage). Here every still is either

- a *procedural room*: random size (3-9 x 3-8 m, 2.4-4 m high), random wall, floor and
  ceiling materials with varied albedo and tint, wall panels (matte and glossy posters,
  whiteboards, tiles, metal sheets), furniture boxes including metallic ones with tinted
  highlights (steel, copper, gold), bright emissive windows (daylight, 5000-10000 K) and
  lamps from warm (2200 K) to daylight, photographed from 0.3-5 m; or
- a viewpoint in one of the explicitly listed ``buildings`` (scenario names), which the
  caller must keep disjoint from the evaluation buildings (``leaked_buildings``).

Then :func:`balance` rescales the rendered ambient A and onboard light S of every still
independently of its content: the ambient share of the 50 % capture (per-pixel
A / (A + 0.5 S) in luminance, median over the image) is drawn log-uniformly in the odds
A/(0.5 S) between ``share`` bounds (default 0.3 % .. 98.5 %, i.e. > 4 decades of the
ambient-to-onboard ratio), and the median brightness of the 50 % capture log-uniformly
in ``brightness``. Share and brightness are thus independent, so darkness no longer
predicts little ambient. Scaling A (or S) by a constant is physically a brighter room
(or a stronger LED / longer exposure): the superposition I = A + k S stays exact.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lightning_pipe.params import defaults
from lightning_pipe.sim.materials import LIBRARY, POSTER_PHOTOS
from lightning_pipe.sim.raycast import PinholeCamera
from lightning_pipe.sim.render import Renderer, render_views
from lightning_pipe.sim.scenarios import build_scenario
from lightning_pipe.sim.scene import Material, Opening, Scene, SceneBuilder
from lightning_pipe.sim.viewpoints import (
    VIEWPOINTS,
    ViewSampling,
    sample_robot_viewpoint,
    sample_viewpoint,
)
from lightning_pipe.stills import PROCEDURAL, still_name

# The keys of a config static/mit block (and of the simulators' --params) that pick the source.
SOURCE_KEYS = ("buildings", "building_fraction", "share", "brightness", "photometry",
               "distance_m", "viewpoints")
PHOTOMETRY = ("relative", "calibrated")
_LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
_BY_NAME = {m.name: m for m in LIBRARY}
WALLS = ("paint_white", "paint_grey", "paint_beige", "brick_wall", "concrete_wall",
         "glazed_tiles", "partition")
FLOORS = ("concrete_floor", "polished_concrete", "terrazzo", "floor_tiles", "carpet", "wood")
CEILINGS = ("ceiling_panels", "ceiling_concrete", "paint_white")
FURNITURE = ("wood", "crate", "lacquer_cabinet", "kitchen_cabinet", "steel_appliance",
             "grass_mat", "pipe_metal", "wood_door")
PANELS = ("whiteboard", "calibration_board", "metal_door", "glazed_tiles", "wood_door")
# Specular tints of metals: steel, aluminium, copper, brass/gold.
METAL_TINTS = ((0.92, 0.94, 0.97), (0.97, 0.97, 0.98), (1.0, 0.72, 0.55), (1.0, 0.85, 0.55))


# The still-source defaults are the config schema's (``static``; ``mit`` holds the same).
_SOURCE = defaults("static")


def _pair(key: str) -> tuple[float, float]:
    low, high = _SOURCE[key]
    return float(low), float(high)


@dataclass(frozen=True)
class LightBalance:
    """Target ambient share and brightness of each still's 50 % capture (see module doc)."""

    share: tuple[float, float] = _pair("share")
    brightness: tuple[float, float] = _pair("brightness")  # median luminance at level 0.5
    level: float = 0.5
    # relative: A and S rescaled together to a drawn brightness; calibrated: S as the robot's
    # LED at its fixed exposure gives it, only A scaled (see balance)
    photometry: str = _SOURCE["photometry"]

    def __post_init__(self) -> None:
        if self.photometry not in PHOTOMETRY:
            raise ValueError(f"photometry must be one of {PHOTOMETRY}, got {self.photometry!r}")
        if not 0 < self.share[0] <= self.share[1] < 1:
            raise ValueError(f"share bounds must satisfy 0 < low <= high < 1, got {self.share}")
        if not 0 < self.brightness[0] <= self.brightness[1]:
            raise ValueError(f"brightness bounds must be 0 < low <= high, got {self.brightness}")


@dataclass(frozen=True)
class StillSource:
    """Where stills come from: procedural rooms and/or the listed ``buildings``."""

    buildings: tuple[str, ...] = tuple(_SOURCE["buildings"])
    building_fraction: float = _SOURCE["building_fraction"]  # share of stills in ``buildings``
    distance_m: tuple[float, float] = _pair("distance_m")
    balance: LightBalance = LightBalance()
    # surface: photographing a surface from distance_m; robot: the robot camera's own poses
    viewpoints: str = _SOURCE["viewpoints"]

    def __post_init__(self) -> None:
        if self.viewpoints not in VIEWPOINTS:
            raise ValueError(f"viewpoints must be one of {VIEWPOINTS}, got {self.viewpoints!r}")
        if not 0.0 <= self.building_fraction <= 1.0:
            raise ValueError(f"building_fraction must be in [0, 1], got {self.building_fraction}")
        if self.building_fraction > 0 and not self.buildings:
            raise ValueError("building_fraction > 0 needs at least one building")
        if not 0.3 <= self.distance_m[0] <= self.distance_m[1]:
            raise ValueError(f"distance_m must satisfy 0.3 <= low <= high, got {self.distance_m}")


def luminance(image: np.ndarray) -> np.ndarray:
    return np.asarray(image, dtype=np.float32) @ _LUMA


def ambient_share(ambient: np.ndarray, light: np.ndarray, level: float = 0.5) -> float:
    """Median over pixels of lum(A) / lum(A + level S): the still's ambient share at ``level``."""
    a, s = luminance(ambient), luminance(light) * np.float32(level)
    total = a + s
    ok = total > 0
    return float(np.median(a[ok] / total[ok])) if ok.any() else float("nan")


def balance(ambient: np.ndarray, light: np.ndarray, rng: np.random.Generator,
            spec: LightBalance = LightBalance()  # noqa: B008
            ) -> tuple[np.ndarray, np.ndarray] | None:
    """(c_a A, c_s S) with a drawn ambient share and brightness; None if S is (almost) absent.

    The odds A/(k S) are drawn log-uniformly, i.e. uniformly in logit(share): equal numbers
    of stills per decade of the ambient-to-onboard ratio.

    ``relative`` photometry then rescales A and S together to a drawn median brightness:
    the still no longer says how strong the onboard light was, so brightness carries no
    information about the share. ``calibrated`` leaves S as rendered, i.e. the robot's own
    LED at the camera's one fixed exposure (the sequences' renderer), and only the ambient
    is scaled; the share is redrawn until the capture's median luminance lies in
    ``brightness`` (the range the fixed exposure was set for), and a view with none is
    rejected (None), so a view the LED alone lights brightly gets only low shares.

    Why calibrated: the robot never changes its exposure or its LED, so on its frames the light's
    radiance at a given level, distance and albedo is a constant of the hardware,
    and an image brighter than the LED can explain at the distances in view holds ambient
    light. With relative photometry that cue is absent from training, and the network
    predicted low shares for bright daylight frames (tunnel_in's first 56 frames: true 0.70,
    CLID 0.16) and high ones for dim corridor frames (true 0.16, CLID 0.69). Trained on
    calibrated stills, with surface or robot viewpoints, CLID's relit sequence frames came
    out worse still (README, CLID), so relative stays the default.
    """
    a, s = luminance(ambient), luminance(light)
    ok = (a > 0) & (s > 0)
    if ok.mean() < 0.5:
        return None
    odds_now = float(np.median(a[ok] / (spec.level * s[ok])))
    lo, hi = (np.log(p / (1 - p)) for p in spec.share)
    if spec.photometry == "calibrated":
        return _calibrated(ambient, light, odds_now, (lo, hi), rng, spec)
    odds = float(np.exp(rng.uniform(lo, hi)))
    ambient = ambient * np.float32(odds / odds_now)
    bright_now = float(np.median(luminance(ambient) + spec.level * s))
    target = float(np.exp(rng.uniform(*np.log(spec.brightness))))
    c = np.float32(target / bright_now)
    return ambient * c, light * c


CALIBRATED_DRAWS = 20


def _calibrated(ambient: np.ndarray, light: np.ndarray, odds_now: float,
                logit_bounds: tuple[float, float], rng: np.random.Generator,
                spec: LightBalance) -> tuple[np.ndarray, np.ndarray] | None:
    """A scaled to a drawn share whose capture at ``spec.level`` the fixed exposure records
    within ``spec.brightness``; S as rendered. None when no draw does."""
    lum_a, lum_s = luminance(ambient), luminance(light) * np.float32(spec.level)
    for _ in range(CALIBRATED_DRAWS):
        c = np.float32(float(np.exp(rng.uniform(*logit_bounds))) / odds_now)
        bright = float(np.median(lum_a * c + lum_s))
        if spec.brightness[0] <= bright <= spec.brightness[1]:
            return ambient * c, light
    return None


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


class _Room:
    """One procedural room; materials are varied copies of the library's."""

    def __init__(self, name: str, rng: np.random.Generator):
        self.rng = rng
        self.b = SceneBuilder(name)
        self.b.add_materials(LIBRARY)
        self._n = 0

    def variant(self, base: str) -> str:
        """A copy of library material ``base`` with a random albedo gain and tint."""
        m = _BY_NAME[base]
        if m.emissive:
            return base
        rng = self.rng
        tint = np.clip(np.asarray(m.tint) * rng.uniform(0.8, 1.2, 3), 0.05, 1.5)
        self._n += 1
        name = f"{base}~{self._n}"
        self.b.materials[name] = dataclasses.replace(
            m, name=name, gain=m.gain * rng.uniform(0.5, 1.3),
            tint=(float(tint[0]), float(tint[1]), float(tint[2])))
        return name

    def metal(self) -> str:
        rng = self.rng
        self._n += 1
        name = f"metal~{self._n}"
        tint = METAL_TINTS[int(rng.integers(len(METAL_TINTS)))]
        self.b.materials[name] = Material(
            name, "brushed", tile_m=rng.uniform(0.4, 1.2), gain=rng.uniform(0.12, 0.5),
            tint=tint, specular=rng.uniform(0.3, 0.8), shininess=_log_uniform(rng, 20, 300),
            specular_tint=tint)
        return name

    def poster(self) -> str:
        photo = POSTER_PHOTOS[int(self.rng.integers(len(POSTER_PHOTOS)))]
        return f"{'glossy' if self.rng.random() < 0.5 else 'poster'}_{photo}"

    def surface(self) -> str:
        """A panel or furniture material: library variant, metal, poster."""
        r = self.rng.random()
        if r < 0.25:
            return self.metal()
        if r < 0.5:
            return self.poster()
        pool = PANELS + FURNITURE
        return self.variant(pool[int(self.rng.integers(len(pool)))])

    def window(self, side: str, room: tuple[tuple[float, float], tuple[float, float]],
               height: float) -> Opening:
        rng, b = self.rng, self.b
        span = room[1] if side in ("x0", "x1") else room[0]
        length = span[1] - span[0]
        width = rng.uniform(0.6, min(3.0, length - 0.6))
        centre = rng.uniform(span[0] + 0.3 + width / 2, span[1] - 0.3 - width / 2)
        bottom = rng.uniform(0.0, 1.0)
        top = rng.uniform(min(bottom + 0.8, height - 0.1), height - 0.05)
        nits = _log_uniform(rng, 80.0, 3000.0)
        cct = rng.uniform(5000.0, 10000.0)
        self._n += 1
        name = f"window~{self._n}"
        b.materials[name] = Material(name, "paint", gain=0.0, emission_nits=nits,
                                     emission_cct_k=cct)
        axis, coord, normal = {"x0": (0, room[0][0], (1, 0, 0)), "x1": (0, room[0][1], (-1, 0, 0)),
                               "y0": (1, room[1][0], (0, 1, 0)),
                               "y1": (1, room[1][1], (0, -1, 0))}[side]
        centre3 = [0.0, 0.0, (bottom + top) / 2]
        centre3[axis] = coord + 0.05 * normal[axis]
        centre3[1 - axis] = centre
        b.window_light(tuple(centre3), normal, width * (top - bottom), nits, cct, ["room"])
        return Opening(side, centre, width, bottom, top, name)


def procedural_room(name: str, rng: np.random.Generator) -> Scene:
    """A random closed room with panels, furniture, windows and lamps (see module doc)."""
    r = _Room(name, rng)
    b = r.b
    lx, ly, height = rng.uniform(3.0, 9.0), rng.uniform(3.0, 8.0), rng.uniform(2.4, 4.0)
    room = ((0.0, lx), (0.0, ly))
    sides = ["x0", "x1", "y0", "y1"]
    rng.shuffle(sides)
    n_windows = int(rng.choice([0, 1, 1, 2]))
    openings = [r.window(side, room, height) for side in sides[:n_windows]]
    b.room("room", *room, height, r.variant(WALLS[int(rng.integers(len(WALLS)))]),
           r.variant(FLOORS[int(rng.integers(len(FLOORS)))]),
           r.variant(CEILINGS[int(rng.integers(len(CEILINGS)))]), openings=openings,
           fill_lux=_log_uniform(rng, 0.3, 40.0), fill_cct_k=rng.uniform(2200.0, 9000.0))
    for _ in range(int(rng.integers(0, 4))):
        on = rng.random() < 0.8
        b.ceiling_lamp(rng.uniform(0.5, lx - 0.5), rng.uniform(0.5, ly - 0.5), height,
                       _log_uniform(rng, 30.0, 1500.0) if on else 0.0,
                       rng.uniform(2200.0, 6500.0), ["room"], size=rng.uniform(0.3, 0.8),
                       panel_nits=None if on else 0.0)
    panel_sides = sides[n_windows:] or sides[-1:]
    for i in range(int(rng.integers(2, 9))):
        side = panel_sides[int(rng.integers(len(panel_sides)))]
        span = room[1] if side in ("x0", "x1") else room[0]
        width = rng.uniform(0.4, min(2.5, span[1] - span[0] - 0.2))
        centre = rng.uniform(span[0] + 0.1 + width / 2, span[1] - 0.1 - width / 2)
        bottom = rng.uniform(0.0, 1.4)
        top = min(bottom + rng.uniform(0.4, 1.6), height - 0.05)
        b.panel(side, *room, centre, width, bottom, top, r.surface(), standoff=0.01 + 0.003 * i)
    for _ in range(int(rng.integers(1, 8))):
        sx, sy = rng.uniform(0.3, 1.6), rng.uniform(0.3, 1.2)
        x0, y0 = rng.uniform(0.1, max(0.11, lx - sx - 0.1)), rng.uniform(0.1, max(0.11, ly - sy - 0.1))
        lid = r.surface() if rng.random() < 0.3 else None
        b.box((x0, x0 + sx), (y0, y0 + sy), (0.0, rng.uniform(0.3, 2.0)), r.surface(), top=lid)
    return b.build()


def still_views(count: int, seed: int, width: int, height: int, purpose: str,
                source: StillSource = StillSource()  # noqa: B008
                ) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """Yield (still name, A, S) for ``count`` balanced stills; names end in the building
    (a scenario name) or ``procedural``. Deterministic in (seed, index, purpose)."""
    camera = PinholeCamera.scaled(width, height)
    sampling = ViewSampling(distance_m=source.distance_m, height_m=(0.3, 1.9))
    stream = {"static": 5, "mit": 7}.get(purpose, 9)
    built: dict[tuple[str, int], tuple[Scene, np.ndarray]] = {}
    for j in range(count):
        rng = np.random.default_rng([int(seed), j, stream])
        for _attempt in range(20):
            path: np.ndarray | None = None
            if rng.random() < source.building_fraction:
                building = source.buildings[int(rng.integers(len(source.buildings)))]
                variant = int(rng.integers(4))
                if (building, variant) not in built:
                    scenario = build_scenario(building, variant)
                    built[(building, variant)] = (scenario.scene,
                                                  scenario.trajectory().matrices)
                scene, path = built[(building, variant)]
            else:
                building = PROCEDURAL
                scene = procedural_room(f"{purpose}{j:04d}", rng)
            try:
                pose = (sample_robot_viewpoint(scene, rng, path)
                        if source.viewpoints == "robot"
                        else sample_viewpoint(scene, rng, sampling))
            except RuntimeError:
                continue
            (ambient, light), = render_views(Renderer(scene, camera), pose, stereo=False)
            balanced = balance(ambient, light, rng, source.balance)
            if balanced is not None:
                break
        else:
            raise RuntimeError(f"still {j}: no usable view in 20 scenes")
        yield still_name(purpose, j, building), balanced[0], balanced[1]


def share_summary(shares: Sequence[float]) -> dict[str, float]:
    """Percentiles of the ambient share and the decades of odds A/(kS) they span."""
    x = np.asarray(shares, dtype=np.float64)
    q = np.percentile(x, [0, 5, 25, 50, 75, 95, 100])
    odds = x / (1 - np.clip(x, 1e-9, 1 - 1e-9))
    out = {f"p{p}": float(v) for p, v in zip((0, 5, 25, 50, 75, 95, 100), q, strict=True)}
    out["below_1pct"] = float(np.mean(x < 0.01))
    out["above_95pct"] = float(np.mean(x > 0.95))
    out["decades"] = float(np.log10(odds.max() / odds.min())) if len(x) else 0.0
    return out


def forbidden_buildings(config: Mapping[str, Any]) -> set[str]:
    """Scenarios of the eval sequences and the online runs: never training-still buildings."""
    out = {str(s.get("scenario", name)) for name, s in (config.get("sequences") or {}).items()
           if s.get("role") == "eval" and s.get("source", "sim") == "sim"}
    runs = ((config.get("policy") or {}).get("online") or {}).get("runs") or {}
    out |= {str(r.get("scenario", name)) for name, r in runs.items()}
    return out


def leaked_buildings(config: Mapping[str, Any]) -> list[str]:
    """Buildings that ``static.buildings`` / ``mit.buildings`` share with evaluation."""
    bad = forbidden_buildings(config)
    used = set((config.get("static") or {}).get("buildings") or []) \
        | set((config.get("mit") or {}).get("buildings") or [])
    return sorted(used & bad)


def check_building_split(config: Mapping[str, Any]) -> None:
    """Refuse a config whose training stills would come from an evaluation building."""
    from lightning_pipe.errors import ConfigError

    leaked = leaked_buildings(config)
    if leaked:
        raise ConfigError("static.buildings / mit.buildings",
                          f"{leaked} are buildings of an eval sequence or an online run; "
                          "CLID's training stills would leak into the evaluation")


def source_params(block: Mapping[str, Any]) -> dict[str, Any]:
    """The still-source keys of a config ``static``/``mit`` block, as simulator params."""
    return {k: block[k] for k in SOURCE_KEYS if k in block}
