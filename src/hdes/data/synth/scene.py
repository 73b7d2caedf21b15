"""Indoor scenes as triangle meshes with procedural materials: rooms, labs, corridors, furniture.

World frame: metres, z up, floor at z = 0; the camera stands near y = 0 looking towards +y.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: material kind -> how `shade_material` paints it
MATERIAL_KINDS = ("planks", "tiles", "carpet", "paint", "wood", "fabric", "metal")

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


def sample_room(rng: np.random.Generator, kind: str, max_depth_m: float) -> Room:
    """A room of `kind` with walls, floor, ceiling, furniture along the walls and ceiling lights."""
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
    return Room(kind, width, length, height, meshes, (x0 + margin, x1 - margin), (0.8, y1 - margin), lights, power)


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
    else:  # metal
        colour = base * (0.9 + 0.1 * fine)
    return np.clip(colour, 0, 1).astype(np.float32)
