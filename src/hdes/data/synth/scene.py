"""Indoor scenes as triangle meshes with procedural materials: rooms, labs, corridors, furniture.

World frame: metres, z up, floor at z = 0; the camera stands near y = 0 looking towards +y.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: material kind -> how `shade_material` paints it
MATERIAL_KINDS = ("planks", "tiles", "carpet", "paint", "wood", "fabric", "metal", "wallpaper", "brick",
                  "concrete", "poster", "window")

WALL_PAINTS = np.array([(235, 230, 220), (220, 225, 230), (200, 210, 190), (240, 225, 200), (190, 200, 215),
                        (225, 205, 190), (245, 245, 245), (180, 175, 170)], np.float32) / 255
FLOOR_COLOURS = np.array([(150, 105, 65), (180, 140, 95), (110, 75, 50), (200, 195, 185), (120, 120, 125),
                          (90, 100, 120), (160, 150, 130)], np.float32) / 255
WOOD_COLOURS = np.array([(140, 95, 55), (95, 60, 35), (190, 150, 105), (60, 45, 35), (230, 225, 215)],
                        np.float32) / 255
FABRIC_COLOURS = np.array([(60, 70, 100), (130, 40, 40), (70, 90, 60), (150, 140, 120), (40, 40, 45),
                           (180, 160, 120), (100, 100, 110)], np.float32) / 255


@dataclass(frozen=True)
class Material:
    kind: str
    colour: tuple[float, float, float]
    accent: tuple[float, float, float]
    scale_m: float = 0.2
    emission: float = 0.0  # > 0: shines with albedo x emission, unlit (windows)
    #: posters and windows: the picture's plane, as (axis u, axis v), lower corner (u, v) and size (m)
    plane: tuple[tuple[int, int], tuple[float, float], tuple[float, float]] | None = None
    seed: int = 0  # posters and windows: their picture


@dataclass
class SceneMeshes:
    """Static geometry: triangles (F, 3, 3) metres and a material index per triangle."""

    triangles: list[np.ndarray] = field(default_factory=list)
    material_ids: list[np.ndarray] = field(default_factory=list)
    materials: list[Material] = field(default_factory=list)

    def add_box(self, lo, hi, material: Material) -> None:
        """Axis-aligned box from corner `lo` to corner `hi` (x, y, z)."""
        self.materials.append(material)
        lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
        corners = np.array([[hi[i] if (k >> i) & 1 else lo[i] for i in range(3)] for k in range(8)], np.float32)
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        tris = [(a, b, c) for q in quads for (a, b, c) in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
        self.triangles.append(corners[np.array(tris)])
        self.material_ids.append(np.full(len(tris), len(self.materials) - 1, np.int32))

    def concatenated(self) -> tuple[np.ndarray, np.ndarray]:
        return np.concatenate(self.triangles), np.concatenate(self.material_ids)


@dataclass(frozen=True)
class Room:
    kind: str  # "room", "lab" or "corridor"
    width_m: float  # along x, centred on x = 0
    length_m: float  # along y, from y = -0.6
    height_m: float
    meshes: SceneMeshes
    #: where people may stand: x range and y range (m)
    floor_x: tuple[float, float]
    floor_y: tuple[float, float]
    lights: np.ndarray  # (L, 3) point-light positions
    light_power: np.ndarray  # (L,)
    light_tints: np.ndarray | None = None  # (L, 3) RGB colour of each light; None = white


def _pick(rng: np.random.Generator, palette: np.ndarray, jitter: float = 0.1) -> tuple[float, float, float]:
    colour = palette[rng.integers(len(palette))] * rng.uniform(1 - jitter, 1 + jitter, 3)
    return tuple(float(c) for c in np.clip(colour, 0, 1))


def _table(meshes: SceneMeshes, x: float, y: float, w: float, d: float, h: float, wood: Material) -> None:
    meshes.add_box((x - w / 2, y - d / 2, h - 0.04), (x + w / 2, y + d / 2, h), wood)
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = x + sx * (w / 2 - 0.05), y + sy * (d / 2 - 0.05)
            meshes.add_box((cx - 0.025, cy - 0.025, 0), (cx + 0.025, cy + 0.025, h - 0.04), wood)


def add_chair(meshes: SceneMeshes, x: float, y_front: float, y_back: float, seat_h: float, material: Material,
              sofa: bool = False) -> None:
    """A chair (or sofa) centred on x whose seat top is at `seat_h`, spanning y_front..y_back,
    with its backrest beyond y_back (the side away from the sitter's front)."""
    half_w = 0.9 if sofa else 0.23
    lo, hi = sorted((y_front, y_back))
    away = 1.0 if y_back > y_front else -1.0
    if sofa:
        meshes.add_box((x - half_w, lo, 0), (x + half_w, hi, seat_h), material)
    else:
        meshes.add_box((x - half_w, lo, seat_h - 0.05), (x + half_w, hi, seat_h), material)
        for cx in (x - half_w + 0.03, x + half_w - 0.03):
            for cy in (lo + 0.03, hi - 0.03):
                meshes.add_box((cx - 0.02, cy - 0.02, 0), (cx + 0.02, cy + 0.02, seat_h - 0.05), material)
    thickness = 0.15 if sofa else 0.05
    b0, b1 = sorted((y_back, y_back + away * thickness))
    meshes.add_box((x - half_w, b0, 0 if sofa else seat_h), (x + half_w, b1, seat_h + (0.45 if sofa else 0.5)),
                   material)


def sample_room(rng: np.random.Generator, kind: str, max_depth_m: float, varied: bool = False) -> Room:
    """A room of `kind` with walls, floor, ceiling, furniture along the walls and ceiling lights.

    varied: domain randomisation: wallpaper, brick and concrete, posters, windows, doors, clutter,
    several tinted lights (drawn after everything else, so `varied=False` rooms stay as they were).
    """
    if kind == "corridor":
        width, length = rng.uniform(2.2, 3.4), rng.uniform(12.0, 20.0)
    elif kind == "lab":
        width, length = rng.uniform(6.0, 9.0), rng.uniform(7.0, min(11.0, max_depth_m + 1.5))
    else:
        width, length = rng.uniform(4.0, 7.5), rng.uniform(4.5, min(9.0, max_depth_m))
    height = rng.uniform(2.5, 3.2)
    meshes = SceneMeshes()
    y0, x0, x1 = -0.6, -width / 2, width / 2
    y1 = y0 + length
    floor_kind = ("tiles", "planks", "carpet")[rng.integers(3)] if kind != "corridor" else "tiles"
    floor = Material(floor_kind, _pick(rng, FLOOR_COLOURS), _pick(rng, FLOOR_COLOURS), rng.uniform(0.15, 0.6))
    paint = Material("paint", _pick(rng, WALL_PAINTS, 0.05), _pick(rng, WALL_PAINTS, 0.05), 1.0)
    accent_wall = Material("paint", _pick(rng, WALL_PAINTS, 0.15), _pick(rng, WALL_PAINTS), 1.0)
    ceiling = Material("paint", (0.93, 0.93, 0.92), (0.9, 0.9, 0.9), 1.0)
    t = 0.1
    meshes.add_box((x0 - t, y0 - t, -t), (x1 + t, y1 + t, 0), floor)
    meshes.add_box((x0 - t, y0 - t, height), (x1 + t, y1 + t, height + t), ceiling)
    meshes.add_box((x0 - t, y0 - t, 0), (x0, y1 + t, height), paint)
    meshes.add_box((x1, y0 - t, 0), (x1 + t, y1 + t, height), paint)
    meshes.add_box((x0, y1, 0), (x1, y1 + t, height), accent_wall if rng.random() < 0.5 else paint)
    meshes.add_box((x0, y0 - t, 0), (x1, y0, height), paint)
    baseboard = Material("wood", _pick(rng, WOOD_COLOURS), _pick(rng, WOOD_COLOURS), 0.3)
    for bx0, bx1 in ((x0, x0 + 0.02), (x1 - 0.02, x1)):
        meshes.add_box((bx0, y0, 0), (bx1, y1, 0.08), baseboard)

    # furniture along the side walls and the far wall
    n_items = {"corridor": rng.integers(1, 4), "lab": rng.integers(4, 8)}.get(kind, rng.integers(3, 7))
    for _ in range(int(n_items)):
        wood = Material("wood", _pick(rng, WOOD_COLOURS), _pick(rng, WOOD_COLOURS), rng.uniform(0.1, 0.4))
        fabric = Material("fabric", _pick(rng, FABRIC_COLOURS), _pick(rng, FABRIC_COLOURS), 0.05)
        metal = Material("metal", (0.6, 0.62, 0.65), (0.4, 0.4, 0.42), 0.3)
        side = rng.choice(["left", "right", "far"]) if kind != "corridor" else rng.choice(["left", "right"])
        item = rng.choice(["cabinet", "shelf", "table", "sofa", "desk", "locker"])
        w, d = rng.uniform(0.6, 1.6), rng.uniform(0.35, 0.7)
        if side == "far":
            cx, cy, ww, dd = rng.uniform(x0 + w / 2, x1 - w / 2), y1 - d / 2 - 0.02, w, d
        else:
            cy = rng.uniform(y0 + 1.0, y1 - 0.6)
            cx = x0 + d / 2 + 0.02 if side == "left" else x1 - d / 2 - 0.02
            ww, dd = d, w
        if item in ("cabinet", "locker"):
            h = rng.uniform(0.8, 2.0)
            meshes.add_box((cx - ww / 2, cy - dd / 2, 0), (cx + ww / 2, cy + dd / 2, h),
                           metal if item == "locker" else wood)
        elif item == "shelf":
            h = rng.uniform(1.2, 2.1)
            for level in np.linspace(0.0, h, int(rng.integers(3, 6))):
                meshes.add_box((cx - ww / 2, cy - dd / 2, level), (cx + ww / 2, cy + dd / 2, level + 0.03), wood)
            meshes.add_box((cx - ww / 2, cy - dd / 2, 0), (cx - ww / 2 + 0.03, cy + dd / 2, h), wood)
            meshes.add_box((cx + ww / 2 - 0.03, cy - dd / 2, 0), (cx + ww / 2, cy + dd / 2, h), wood)
        elif item in ("table", "desk"):
            _table(meshes, cx, cy, ww, dd, rng.uniform(0.7, 0.78), wood)
        elif side == "far":
            add_chair(meshes, cx, cy - 0.3, cy + 0.2, 0.45, fabric, sofa=True)
        else:  # a bench along the side wall
            meshes.add_box((cx - ww / 2, cy - dd / 2, 0), (cx + ww / 2, cy + dd / 2, 0.45), fabric)
    margin = 0.5
    n_lights = 1 if kind != "corridor" else int(np.ceil(length / 4))
    lights = np.array([(rng.uniform(x0 + 1, x1 - 1) if width > 2.5 else 0.0,
                        y0 + (i + 0.5) * length / n_lights if kind == "corridor" else rng.uniform(1.0, length * 0.6),
                        height - 0.15) for i in range(n_lights)], np.float32)
    power = rng.uniform(6.0, 14.0, n_lights).astype(np.float32)
    tints = np.ones((n_lights, 3), np.float32)
    if varied:
        walls = _vary_surfaces(rng, meshes, (x0, x1, y0, y1, height))
        _decorate_walls(rng, meshes, walls, (x0, x1, y0, y1, height))
        for _ in range(int(rng.integers(2, 9))):
            add_clutter(rng, meshes, float(rng.uniform(x0 + 0.3, x1 - 0.3)),
                        float(rng.uniform(y0 + 1.5, y1 - 0.3)))
        n_extra = int(rng.integers(0, 3))
        extra = np.array([(rng.uniform(x0 + 0.5, x1 - 0.5), rng.uniform(0.5, length * 0.8),
                           rng.uniform(1.0, height - 0.1)) for _ in range(n_extra)], np.float32).reshape(-1, 3)
        lights = np.concatenate([lights, extra])
        power = np.concatenate([power * rng.uniform(0.3, 2.0), rng.uniform(2.0, 10.0, n_extra)]).astype(np.float32)
        kelvin = rng.uniform(2700, 6500, len(lights))
        tints = np.stack([_tint(k) for k in kelvin]).astype(np.float32)
    return Room(kind, width, length, height, meshes, (x0 + margin, x1 - margin), (0.8, y1 - margin), lights, power,
                tints)


def _tint(kelvin: float) -> np.ndarray:
    """Approximate RGB of a light of colour temperature `kelvin`, normalised to mean 1."""
    t = (kelvin - 2700) / 3800  # 0 warm .. 1 daylight
    rgb = np.array([1.0, 0.78 + 0.2 * t, 0.55 + 0.45 * t])
    return rgb / rgb.mean()


def _random_colour(rng: np.random.Generator, saturation: float = 0.6) -> tuple[float, float, float]:
    """A random colour: any hue, saturation up to `saturation`, mid to bright value."""
    hue, sat, val = rng.random(), rng.uniform(0, saturation), rng.uniform(0.25, 0.95)
    rgb = val * (1 - sat * np.clip(np.abs((hue * 6 + np.array([0, 4, 2])) % 6 - 3) - 1, 0, 1)[::-1])
    return tuple(float(c) for c in rgb)


def _vary_surfaces(rng: np.random.Generator, meshes: SceneMeshes, bounds) -> list[int]:
    """Repaint floor and walls with random patterns; returns the material indices of the walls."""
    floor = Material(("planks", "tiles", "carpet", "concrete")[rng.integers(4)], _random_colour(rng, 0.4),
                     _random_colour(rng, 0.4), float(rng.uniform(0.1, 0.6)))
    meshes.materials[0] = floor
    walls = [2, 3, 4, 5]
    for index in walls:
        kind = ("paint", "wallpaper", "brick", "concrete", "wallpaper", "paint")[rng.integers(6)]
        meshes.materials[index] = Material(kind, _random_colour(rng, 0.5), _random_colour(rng, 0.7),
                                           float(rng.uniform(0.05, 0.4)), seed=int(rng.integers(1 << 30)))
    return walls


def _decorate_walls(rng: np.random.Generator, meshes: SceneMeshes, walls: list[int], bounds) -> None:
    """Posters and framed pictures, windows with a bright outside, doors: on the side and far walls."""
    x0, x1, y0, y1, height = bounds
    for _ in range(int(rng.integers(1, 6))):
        side = int(rng.integers(3))  # 0 left, 1 right, 2 far
        w, h = float(rng.uniform(0.3, 1.6)), float(rng.uniform(0.3, 1.3))
        kind = ("poster", "poster", "window", "door")[rng.integers(4)]
        if kind == "door":
            w, h = float(rng.uniform(0.8, 1.0)), float(rng.uniform(1.95, 2.15))
        bottom = 0.0 if kind == "door" else float(rng.uniform(0.6, max(0.61, height - h - 0.2)))
        if side == 2:
            u0 = float(rng.uniform(x0 + 0.1, max(x0 + 0.11, x1 - w - 0.1)))
            lo, hi, plane = (u0, y1 - 0.02, bottom), (u0 + w, y1, bottom + h), ((0, 2), (u0, bottom), (w, h))
        else:
            u0 = float(rng.uniform(y0 + 0.5, max(y0 + 0.51, y1 - w - 0.1)))
            x = x0 if side == 0 else x1 - 0.02
            lo, hi, plane = (x, u0, bottom), (x + 0.02, u0 + w, bottom + h), ((1, 2), (u0, bottom), (w, h))
        if kind == "door":
            meshes.add_box(lo, hi, Material("wood", _random_colour(rng, 0.4), _random_colour(rng), 0.3))
            continue
        meshes.add_box(lo, hi, Material(kind, _random_colour(rng, 0.9), _random_colour(rng, 0.9), 0.1,
                                        emission=float(rng.uniform(1.2, 3.0)) if kind == "window" else 0.0,
                                        plane=plane, seed=int(rng.integers(1 << 30))))


def add_clutter(rng: np.random.Generator, meshes: SceneMeshes, x: float, y: float) -> None:
    """One free-standing object at (x, y): boxes, bags, plants, lamps, screens on tables, chairs, coat racks,
    shelves (the generator also puts them beside people, as hard negatives)."""
    item = ("box", "bag", "plant", "lamp", "screen", "chair", "rack", "shelf")[rng.integers(8)]
    colour = Material(("fabric", "wood", "metal", "paint")[rng.integers(4)], _random_colour(rng, 0.8),
                      _random_colour(rng, 0.8), float(rng.uniform(0.05, 0.3)))
    if item == "box":
        w, d, h = rng.uniform(0.2, 0.7, 3)
        meshes.add_box((x - w / 2, y - d / 2, 0), (x + w / 2, y + d / 2, h), colour)
        if rng.random() < 0.5:  # a stack
            meshes.add_box((x - w / 3, y - d / 3, h), (x + w / 3, y + d / 3, h + rng.uniform(0.15, 0.4)), colour)
    elif item == "bag":
        w, d, h = rng.uniform(0.25, 0.5), rng.uniform(0.15, 0.3), rng.uniform(0.3, 0.6)
        meshes.add_box((x - w / 2, y - d / 2, 0), (x + w / 2, y + d / 2, h), colour)
        meshes.add_box((x - w / 4, y - 0.01, h), (x + w / 4, y + 0.01, h + 0.12), colour)
    elif item == "plant":
        pot = Material("paint", _random_colour(rng, 0.5), _random_colour(rng), 0.1)
        meshes.add_box((x - 0.15, y - 0.15, 0), (x + 0.15, y + 0.15, 0.35), pot)
        leaf = Material("fabric", (0.15 + 0.2 * rng.random(), 0.35 + 0.3 * rng.random(), 0.1 + 0.15 * rng.random()),
                        (0.1, 0.3, 0.1), 0.02)
        for _ in range(int(rng.integers(4, 9))):
            cx, cy, cz = x + rng.uniform(-0.3, 0.3), y + rng.uniform(-0.3, 0.3), rng.uniform(0.4, 1.5)
            s = rng.uniform(0.08, 0.25)
            meshes.add_box((cx - s, cy - s, cz - s / 2), (cx + s, cy + s, cz + s / 2), leaf)
    elif item == "lamp":
        h = rng.uniform(1.2, 1.8)
        meshes.add_box((x - 0.15, y - 0.15, 0), (x + 0.15, y + 0.15, 0.03), colour)
        meshes.add_box((x - 0.015, y - 0.015, 0), (x + 0.015, y + 0.015, h), colour)
        meshes.add_box((x - 0.2, y - 0.2, h), (x + 0.2, y + 0.2, h + 0.25),
                       Material("fabric", _random_colour(rng, 0.3), _random_colour(rng), 0.05))
    elif item == "screen":
        wood = Material("wood", _random_colour(rng, 0.4), _random_colour(rng), 0.2)
        _table(meshes, x, y, 1.2, 0.6, 0.75, wood)
        meshes.add_box((x - 0.3, y - 0.02, 0.8), (x + 0.3, y + 0.02, 1.15), Material("metal", (0.05, 0.05, 0.06),
                                                                                       (0.1, 0.1, 0.12), 0.3))
        meshes.add_box((x - 0.03, y - 0.03, 0.75), (x + 0.03, y + 0.03, 0.8), colour)
    elif item == "chair":
        seat = float(rng.uniform(0.42, 0.5))
        front = float(rng.choice([-1.0, 1.0]))
        add_chair(meshes, x, y + 0.22 * front, y - 0.22 * front, seat, colour, sofa=False)
    elif item == "rack":  # a coat rack with coats: tall, thin, person-sized
        meshes.add_box((x - 0.025, y - 0.025, 0), (x + 0.025, y + 0.025, 1.8), colour)
        coat = Material("fabric", _random_colour(rng, 0.6), _random_colour(rng), 0.05)
        for _ in range(int(rng.integers(1, 4))):
            ox, oy = rng.uniform(-0.15, 0.15, 2)
            meshes.add_box((x + ox - 0.2, y + oy - 0.1, rng.uniform(0.6, 1.0)), (x + ox + 0.2, y + oy + 0.1, 1.7), coat)
    else:  # a free-standing shelf with objects on it
        w, d, h = rng.uniform(0.6, 1.2), rng.uniform(0.3, 0.45), rng.uniform(1.0, 2.0)
        levels = np.linspace(0.0, h, int(rng.integers(3, 6)))
        for level in levels:
            meshes.add_box((x - w / 2, y - d / 2, level), (x + w / 2, y + d / 2, level + 0.03), colour)
            for _ in range(int(rng.integers(0, 5))):
                ox, ow = rng.uniform(-w / 2 + 0.05, w / 2 - 0.15), rng.uniform(0.05, 0.15)
                meshes.add_box((x + ox, y - d / 3, level + 0.03), (x + ox + ow, y + d / 3,
                                                                   level + 0.03 + rng.uniform(0.08, 0.3)),
                               Material("paint", _random_colour(rng, 0.9), _random_colour(rng), 0.1))
        for sx in (-1, 1):
            meshes.add_box((x + sx * w / 2 - 0.015, y - d / 2, 0), (x + sx * w / 2 + 0.015, y + d / 2, h), colour)


def _hash(p: np.ndarray) -> np.ndarray:
    """Deterministic pseudo-random values in [0, 1) from integer lattice coords (..., 3)."""
    h = np.sin(p[..., 0] * 127.1 + p[..., 1] * 311.7 + p[..., 2] * 74.7) * 43758.5453
    return h - np.floor(h)


def shade_material(material: Material, points: np.ndarray) -> np.ndarray:
    """Albedo (N, 3) of a material at world points (N, 3)."""
    base, accent = np.asarray(material.colour, np.float32), np.asarray(material.accent, np.float32)
    s = material.scale_m
    fine = _hash(np.floor(points / 0.01))[:, None]
    if material.kind == "planks":
        plank = np.floor(points[:, 0] / s)
        tone = _hash(np.stack([plank, plank * 0, np.floor(points[:, 1] / (6 * s))], -1))[:, None]
        grain = 0.5 + 0.5 * np.sin(points[:, 1:2] * 40.0 + 6.0 * tone)
        colour = base * (0.8 + 0.35 * tone) * (0.93 + 0.07 * grain)
        seam = (np.abs(points[:, 0] / s - np.round(points[:, 0] / s)) < 0.02)[:, None]
        colour = np.where(seam, colour * 0.6, colour)
    elif material.kind == "tiles":
        cell = np.floor(points[:, :2] / s)
        checker = ((cell[:, 0] + cell[:, 1]) % 2)[:, None]
        colour = np.where(checker > 0, base, 0.7 * base + 0.3 * accent)
        frac = points[:, :2] / s - cell
        grout = ((frac < 0.03) | (frac > 0.97)).any(1)[:, None]
        colour = np.where(grout, 0.55 * base + 0.2, colour)
    elif material.kind == "carpet":
        colour = base * (0.85 + 0.25 * fine)
    elif material.kind == "paint":
        blotch = _hash(np.floor(points / 0.4))[:, None]
        colour = base * (0.96 + 0.04 * blotch + 0.02 * fine)
    elif material.kind == "wood":
        grain = 0.5 + 0.5 * np.sin((points[:, 0:1] + points[:, 1:2]) * 60.0 + points[:, 2:3] * 7.0)
        colour = base * (0.88 + 0.12 * grain)
    elif material.kind == "fabric":
        weave = 0.5 + 0.5 * np.sin(points[:, 0:1] * 600) * np.sin(points[:, 2:3] * 600)
        colour = base * (0.88 + 0.08 * weave + 0.08 * fine)
    elif material.kind == "wallpaper":
        u = points[:, 0] + points[:, 1]
        motif = _hash(np.array([[material.seed % 97, material.seed % 89, 1]], np.float32))[0]
        stripes = np.sin(u / s * np.pi) > (motif - 0.5)
        dots = (np.sin(u / (0.5 * s) * np.pi) * np.sin(points[:, 2] / (0.5 * s) * np.pi)) > 0.6 + 0.3 * motif
        pattern = (stripes ^ dots) if motif > 0.5 else stripes
        colour = np.where(pattern[:, None], base, accent) * (0.97 + 0.03 * fine)
    elif material.kind == "brick":
        course = np.floor(points[:, 2] / 0.075)
        along = points[:, 0] + points[:, 1] + 0.11 * (course % 2)
        brick = np.floor(along / 0.22)
        tone = _hash(np.stack([brick, course, brick * 0 + 3], -1))[:, None]
        mortar = ((points[:, 2] / 0.075 - course) < 0.12) | ((along / 0.22 - brick) < 0.05)
        colour = np.where(mortar[:, None], 0.5 * accent + 0.4, base * (0.75 + 0.4 * tone))
    elif material.kind == "concrete":
        coarse = _hash(np.floor(points / 0.3))[:, None]
        mid = _hash(np.floor(points / 0.05) + 7)[:, None]
        colour = base * (0.82 + 0.12 * coarse + 0.08 * mid + 0.06 * fine)
    elif material.kind in ("poster", "window"):
        colour = _picture(material, points)
    else:  # metal
        colour = base * (0.9 + 0.1 * fine)
    return np.clip(colour, 0, 1).astype(np.float32)


def _picture(material: Material, points: np.ndarray) -> np.ndarray:
    """A procedural picture in the material's plane: a gradient with random shapes, stripes and text
    lines (posters), or a sky over a skyline of buildings and trees (windows); (N, 3) albedo."""
    (iu, iv), (u0, v0), (w, h) = material.plane
    u = np.clip((points[:, iu] - u0) / w, 0, 1)
    v = np.clip((points[:, iv] - v0) / h, 0, 1)  # 0 bottom, 1 top
    rng = np.random.default_rng(material.seed)
    base, accent = np.asarray(material.colour, np.float32), np.asarray(material.accent, np.float32)
    if material.kind == "window":
        sky = np.array([0.55, 0.7, 0.95]) * (0.8 + 0.4 * v[:, None])
        colour = np.broadcast_to(sky, (len(u), 3)).astype(np.float32).copy()
        for _ in range(int(rng.integers(2, 7))):
            left, width, top = rng.random(), rng.uniform(0.1, 0.4), rng.uniform(0.2, 0.8)
            inside = (u > left) & (u < left + width) & (v < top)
            tone = rng.choice([np.array([0.3, 0.45, 0.2]), rng.uniform(0.3, 0.8, 3)])
            colour[inside] = tone * (0.8 + 0.2 * np.sin(v[inside] * 60) ** 2)[:, None]
        edge = (u < 0.03) | (u > 0.97) | (v < 0.03) | (v > 0.97) | (np.abs(u - 0.5) < 0.01)
        colour[edge] = 0.9
        return colour
    colour = base * (1 - v[:, None]) + accent * v[:, None]
    for _ in range(int(rng.integers(2, 8))):
        shape, cu, cv, r = rng.integers(3), rng.random(), rng.random(), rng.uniform(0.05, 0.4)
        fill = rng.random(3)
        if shape == 0:
            inside = (u - cu) ** 2 + (v - cv) ** 2 < r * r
        elif shape == 1:
            inside = (np.abs(u - cu) < r) & (np.abs(v - cv) < r * rng.uniform(0.3, 1.5))
        else:
            inside = (np.sin((u * rng.uniform(-1, 1) + v) * rng.uniform(10, 40)) > 0.5) & (np.abs(v - cv) < r)
        colour[inside] = fill
    text = (np.abs(v - 0.12) < 0.06) & (np.sin(u * 180) > 0) & (u > 0.1) & (u < 0.9)
    colour[text] = 1 - base
    frame = (u < 0.025) | (u > 0.975) | (v < 0.025) | (v > 0.975)
    colour[frame] = accent * 0.4
    return colour.astype(np.float32)
