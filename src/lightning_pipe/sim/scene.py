"""Indoor scenes from axis-aligned, one-sided, textured quads, plus the lights in them.

Axis-aligned quads keep ray casting exact and vectorised (one division per ray and
quad) while still giving rooms, corridors, doorways, boards and furniture. Every quad
has a front side; the camera always stands inside the rooms, so back faces are culled,
which also lets two rooms share a wall plane without z-fighting.

Units: metres; light intensities in candela, illuminance in lux, radiance in cd/m^2
(nits). The camera turns radiance into the linear unit with one fixed exposure gain.

Zones are the rooms: light does not cross walls (no shadow rays), so each lamp lights the
zones it is declared in, and each zone adds a constant indirect "fill" illuminance that
stands in for inter-reflections.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from lightning_pipe.sim.colour import cct_to_rgb

Vec3 = tuple[float, float, float]


def _vec3(v: Sequence[float]) -> Vec3:
    """A 3-vector as a tuple of floats (callers pass lists and int tuples too)."""
    x, y, z = v
    return (float(x), float(y), float(z))
# In-plane axes of a quad whose normal is along axis a: (u_axis, v_axis).
PLANE_AXES = {0: (1, 2), 1: (0, 2), 2: (0, 1)}


@dataclass(frozen=True)
class Material:
    """Surface appearance: albedo = clip(gain * tint * texture + offset), Blinn-Phong lobe.

    ``mapping = "tile"`` repeats the texture every ``tile_m`` metres (world-scale UVs);
    ``"fit"`` stretches it once over the quad (posters, boards). ``emission_nits`` makes
    the quad a light-emitting surface (window, lamp panel) of that radiance.
    """

    name: str
    texture: str = "paint"
    mapping: str = "tile"
    tile_m: float = 1.0
    gain: float = 1.0
    offset: float = 0.0
    tint: Vec3 = (1.0, 1.0, 1.0)
    specular: float = 0.0
    shininess: float = 10.0
    specular_tint: Vec3 = (1.0, 1.0, 1.0)
    emission_nits: float = 0.0
    emission_cct_k: float = 6500.0

    def __post_init__(self) -> None:
        if self.mapping not in ("tile", "fit"):
            raise ValueError(f"material {self.name}: mapping must be 'tile' or 'fit'")
        if self.tile_m <= 0 or self.shininess <= 0 or not 0 <= self.specular <= 1:
            raise ValueError(f"material {self.name}: need tile_m > 0, shininess > 0, "
                             f"0 <= specular <= 1")

    @property
    def reflective(self) -> bool:
        """Glossy enough that the onboard light can blow out a highlight on it."""
        return self.specular >= 0.1

    @property
    def emissive(self) -> bool:
        return self.emission_nits > 0


@dataclass(frozen=True)
class Quad:
    """An axis-aligned rectangle: plane ``x[axis] = coord``, bounds on the two in-plane
    axes (ascending axis order), front normal along ``facing`` * e_axis."""

    axis: int
    coord: float
    lo: tuple[float, float]
    hi: tuple[float, float]
    facing: int
    material: str

    def __post_init__(self) -> None:
        if self.axis not in (0, 1, 2) or self.facing not in (-1, 1):
            raise ValueError(f"bad quad axis {self.axis} / facing {self.facing}")
        if not (self.lo[0] < self.hi[0] and self.lo[1] < self.hi[1]):
            raise ValueError(f"empty quad {self.lo} .. {self.hi}")

    def corners(self) -> np.ndarray:
        """(4, 3) corners in order around the rectangle."""
        ua, va = PLANE_AXES[self.axis]
        out = np.zeros((4, 3))
        out[:, self.axis] = self.coord
        for i, (a, b) in enumerate(((0, 0), (1, 0), (1, 1), (0, 1))):
            out[i, ua] = (self.lo[0], self.hi[0])[a]
            out[i, va] = (self.lo[1], self.hi[1])[b]
        return out

    @property
    def normal(self) -> np.ndarray:
        n = np.zeros(3)
        n[self.axis] = self.facing
        return n

    @property
    def centre(self) -> np.ndarray:
        return self.corners().mean(axis=0)

    @property
    def area(self) -> float:
        return (self.hi[0] - self.lo[0]) * (self.hi[1] - self.lo[1])


@dataclass(frozen=True)
class PointLight:
    """A lamp: ``intensity_cd`` peak candela, ``I(theta) = I0 cos^exponent`` about
    ``direction`` (None: isotropic), lighting only ``zones``. ``radius_m`` regularises
    the near field like a disk source: E = I cos / (d^2 + r^2)."""

    position: Vec3
    intensity_cd: float
    cct_k: float
    zones: tuple[str, ...]
    direction: Vec3 | None = (0.0, 0.0, -1.0)
    exponent: float = 1.0
    radius_m: float = 0.1


@dataclass(frozen=True)
class Zone:
    """A room-sized box of space with its own indirect fill illuminance (lux) and colour."""

    name: str
    lo: Vec3
    hi: Vec3
    fill_lux: float = 0.0
    fill_cct_k: float = 4000.0

    def contains(self, p: np.ndarray, margin: float = 1e-6) -> bool:
        return bool(np.all(p >= np.asarray(self.lo) - margin)
                    and np.all(p <= np.asarray(self.hi) + margin))


@dataclass
class Scene:
    """A compiled scene: quad arrays for the ray caster and per-quad shading tables."""

    name: str
    quads: list[Quad]
    materials: dict[str, Material]
    lights: list[PointLight]
    zones: list[Zone]
    solids: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.quads:
            raise ValueError(f"scene {self.name} has no quads")
        for q in self.quads:
            if q.material not in self.materials:
                raise ValueError(f"scene {self.name}: quad uses unknown material {q.material}")
        zone_names = [z.name for z in self.zones]
        for light in self.lights:
            unknown = set(light.zones) - set(zone_names)
            if unknown:
                raise ValueError(f"scene {self.name}: light in unknown zones {unknown}")
        self.material_names = sorted(self.materials)
        mat_index = {m: i for i, m in enumerate(self.material_names)}
        self.quad_axis = np.array([q.axis for q in self.quads], dtype=np.int64)
        self.quad_coord = np.array([q.coord for q in self.quads], dtype=np.float64)
        self.quad_lo = np.array([q.lo for q in self.quads], dtype=np.float64)
        self.quad_hi = np.array([q.hi for q in self.quads], dtype=np.float64)
        self.quad_facing = np.array([q.facing for q in self.quads], dtype=np.float64)
        self.quad_material = np.array([mat_index[q.material] for q in self.quads], dtype=np.int64)
        self.quad_normal = np.array([q.normal for q in self.quads], dtype=np.float32)
        self.quad_corners = np.stack([q.corners() for q in self.quads])
        # The zone a quad's front side looks into (-1: outside every zone).
        self.quad_zone = np.array([self._zone_of(q.centre + 0.02 * q.normal)
                                   for q in self.quads], dtype=np.int64)
        self.zone_fill = np.array(
            [z.fill_lux * cct_to_rgb(z.fill_cct_k) for z in self.zones] + [np.zeros(3)],
            dtype=np.float32)  # last row: "no zone"
        zone_index = {z.name: i for i, z in enumerate(self.zones)}
        self.light_zone_mask = np.zeros((len(self.lights), len(self.zones) + 1), dtype=bool)
        for j, light in enumerate(self.lights):
            for name in light.zones:
                self.light_zone_mask[j, zone_index[name]] = True

    def _zone_of(self, p: np.ndarray) -> int:
        for i, z in enumerate(self.zones):
            if z.contains(p):
                return i
        return len(self.zones)

    def material(self, index: int) -> Material:
        return self.materials[self.material_names[index]]

    def inside_free_space(self, p: np.ndarray, clearance: float = 0.0) -> bool:
        """Whether ``p`` is inside some zone and outside every solid (furniture) box."""
        if self._zone_of(p) == len(self.zones):
            return False
        return all(not _inside(p, lo, hi, clearance) for lo, hi in self.solids)


def _inside(p: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: float) -> bool:
    return bool(np.all(p > lo - margin) and np.all(p < hi + margin))


@dataclass(frozen=True)
class Opening:
    """A hole in a room wall: ``side`` in {x0, x1, y0, y1}, centred at ``centre`` along
    the wall, ``width`` wide, from ``bottom`` to ``top`` height; ``material`` (optional)
    fills it with a quad (a window, a closed door)."""

    side: str
    centre: float
    width: float
    bottom: float = 0.0
    top: float = 2.1
    material: str | None = None


@dataclass
class SceneBuilder:
    """Convenience constructors for rooms, boxes, wall panels and lamps."""

    name: str
    materials: dict[str, Material] = field(default_factory=dict)
    quads: list[Quad] = field(default_factory=list)
    lights: list[PointLight] = field(default_factory=list)
    zones: list[Zone] = field(default_factory=list)
    solids: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def add_materials(self, materials: Sequence[Material]) -> None:
        for m in materials:
            self.materials[m.name] = m

    def quad(self, axis: int, coord: float, lo: tuple[float, float], hi: tuple[float, float],
             facing: int, material: str) -> None:
        self.quads.append(Quad(axis, float(coord), (float(lo[0]), float(lo[1])),
                               (float(hi[0]), float(hi[1])), facing, material))

    def room(self, name: str, x: tuple[float, float], y: tuple[float, float], height: float,
             wall: str, floor: str, ceiling: str, openings: Sequence[Opening] = (),
             fill_lux: float = 0.0, fill_cct_k: float = 4000.0,
             open_sides: Sequence[str] = ()) -> None:
        """A box room (zone ``name``) with inward-facing walls, floor and ceiling.

        ``open_sides`` leaves a whole wall out (where a neighbouring room continues).
        """
        (x0, x1), (y0, y1) = x, y
        self.zones.append(Zone(name, (x0, y0, 0.0), (x1, y1, height), fill_lux, fill_cct_k))
        self.quad(2, 0.0, (x0, y0), (x1, y1), +1, floor)
        self.quad(2, height, (x0, y0), (x1, y1), -1, ceiling)
        sides = {"x0": (0, x0, +1, (y0, y1)), "x1": (0, x1, -1, (y0, y1)),
                 "y0": (1, y0, +1, (x0, x1)), "y1": (1, y1, -1, (x0, x1))}
        for side, (axis, coord, facing, span) in sides.items():
            if side in open_sides:
                continue
            holes = sorted((o for o in openings if o.side == side), key=lambda o: o.centre)
            self._wall(axis, coord, facing, span, height, wall, holes)

    def _wall(self, axis: int, coord: float, facing: int, span: tuple[float, float],
              height: float, material: str, holes: Sequence[Opening]) -> None:
        cursor = span[0]
        for hole in holes:
            a, b = hole.centre - hole.width / 2, hole.centre + hole.width / 2
            if not (span[0] <= a < b <= span[1]) or a < cursor:
                raise ValueError(f"{self.name}: opening {hole} outside its wall or overlapping")
            if a > cursor:
                self.quad(axis, coord, (cursor, 0.0), (a, height), facing, material)
            if hole.bottom > 0:
                self.quad(axis, coord, (a, 0.0), (b, hole.bottom), facing, material)
            if hole.top < height:
                self.quad(axis, coord, (a, hole.top), (b, height), facing, material)
            if hole.material is not None:
                self.quad(axis, coord, (a, hole.bottom), (b, hole.top), facing, hole.material)
            cursor = b
        if cursor < span[1]:
            self.quad(axis, coord, (cursor, 0.0), (span[1], height), facing, material)

    def box(self, x: tuple[float, float], y: tuple[float, float], z: tuple[float, float],
            material: str, top: str | None = None, bottom: bool = False) -> None:
        """A solid furniture box with outward faces (``top`` may differ, e.g. a desk)."""
        (x0, x1), (y0, y1), (z0, z1) = x, y, z
        self.quad(0, x0, (y0, z0), (y1, z1), -1, material)
        self.quad(0, x1, (y0, z0), (y1, z1), +1, material)
        self.quad(1, y0, (x0, z0), (x1, z1), -1, material)
        self.quad(1, y1, (x0, z0), (x1, z1), +1, material)
        self.quad(2, z1, (x0, y0), (x1, y1), +1, top or material)
        if bottom:
            self.quad(2, z0, (x0, y0), (x1, y1), -1, material)
        self.solids.append((np.array([x0, y0, z0]), np.array([x1, y1, z1])))

    def panel(self, side: str, room_x: tuple[float, float], room_y: tuple[float, float],
              centre: float, width: float, bottom: float, top: float, material: str,
              standoff: float = 0.01) -> None:
        """A flat panel (poster, whiteboard, door) hung on a room wall, facing inward."""
        axis, coord, facing = {"x0": (0, room_x[0], +1), "x1": (0, room_x[1], -1),
                               "y0": (1, room_y[0], +1), "y1": (1, room_y[1], -1)}[side]
        self.quad(axis, coord + facing * standoff, (centre - width / 2, bottom),
                  (centre + width / 2, top), facing, material)

    def ceiling_lamp(self, x: float, y: float, height: float, intensity_cd: float,
                     cct_k: float, zones: Sequence[str], size: float = 0.6,
                     panel_nits: float | None = None, material_name: str | None = None) -> None:
        """A recessed lamp: a bright emissive panel under the ceiling plus its point light."""
        area = size * size
        nits = panel_nits if panel_nits is not None else intensity_cd / area
        if nits > 0:
            name = material_name or f"lamp_{int(cct_k)}_{int(nits)}"
            self.materials.setdefault(name, Material(name, texture="paint", gain=0.0,
                                                     emission_nits=nits, emission_cct_k=cct_k))
            self.quad(2, height - 0.005, (x - size / 2, y - size / 2),
                      (x + size / 2, y + size / 2), -1, name)
        if intensity_cd > 0:
            self.lights.append(PointLight((x, y, height - 0.05), intensity_cd, cct_k,
                                          tuple(zones), (0.0, 0.0, -1.0), 1.0,
                                          radius_m=size / 2))

    def window_light(self, quad_centre: Sequence[float], normal: Sequence[float], area: float,
                     nits: float, cct_k: float, zones: Sequence[str]) -> None:
        """The light an emissive window of ``area`` and radiance ``nits`` throws into the
        room: a Lambertian emitter, I(theta) = L * area * cos(theta), disk-regularised."""
        self.lights.append(PointLight(_vec3(quad_centre), nits * area, cct_k, tuple(zones),
                                      _vec3(normal), 1.0,
                                      radius_m=float(np.sqrt(area / np.pi))))

    def build(self) -> Scene:
        used = {q.material for q in self.quads}
        missing = used - set(self.materials)
        if missing:
            raise ValueError(f"scene {self.name}: quads use unknown materials {sorted(missing)}")
        materials = {k: m for k, m in self.materials.items() if k in used}
        return Scene(self.name, list(self.quads), materials, list(self.lights),
                     list(self.zones), list(self.solids))
