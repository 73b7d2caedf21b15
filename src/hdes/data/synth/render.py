"""Embree ray casting of a scene: RGB, exact camera-z depth and person instance ids per pixel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

from ..format import Intrinsics
from .scene import SceneMeshes, shade_material


@dataclass(frozen=True)
class Camera:
    """Pinhole camera: position (m, world), yaw about z (0 looks along +y), pitch down and roll
    (clockwise as seen from behind the camera) in radians."""

    intrinsics: Intrinsics
    width: int
    height: int
    position: tuple[float, float, float]
    yaw: float
    pitch: float
    roll: float = 0.0

    def rotation(self) -> np.ndarray:
        """(3, 3) camera-to-world: columns are the camera's x (right), y (down), z (forward)."""
        cy, sy, cp, sp = np.cos(self.yaw), np.sin(self.yaw), np.cos(self.pitch), np.sin(self.pitch)
        forward = np.array([sy * cp, cy * cp, -sp])
        right = np.array([cy, -sy, 0.0])
        down = np.cross(forward, right)
        cr, sr = np.cos(self.roll), np.sin(self.roll)
        right, down = cr * right + sr * down, cr * down - sr * right
        return np.stack([right, down, forward], axis=1).astype(np.float32)

    def rays(self) -> np.ndarray:
        """(H·W, 3) world ray directions whose camera-z component is 1 (so t = depth)."""
        k = self.intrinsics
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float32), np.arange(self.height, dtype=np.float32))
        camera_dirs = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], -1).reshape(-1, 3)
        return camera_dirs @ self.rotation().T


@dataclass(frozen=True)
class PersonMesh:
    vertices: np.ndarray  # (V, 3) world metres
    faces: np.ndarray  # (F, 3)
    colours: np.ndarray  # (V, 3) RGB in [0, 1]


@dataclass(frozen=True)
class Rendering:
    rgb: np.ndarray  # (H, W, 3) float32 in [0, 1]
    depth_m: np.ndarray  # (H, W) float32 camera z, 0 where nothing was hit
    instance: np.ndarray  # (H, W) uint8, k for person k (1-based), 0 otherwise
    albedo: np.ndarray  # (H, W) float32 luminance of the surface colour (for the sensor model)


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    face_normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    index = faces.reshape(-1)
    normals = np.stack([np.bincount(index, np.repeat(face_normals[:, k], 3), len(vertices)) for k in range(3)], 1)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)


def render(camera: Camera, room_meshes: SceneMeshes, lights: np.ndarray, light_power: np.ndarray,
           people: list[PersonMesh], ambient: float = 0.45, light_tints: np.ndarray | None = None) -> Rendering:
    """Cast one ray per pixel, shade with point lights (shadows from the strongest) and ambient light.

    light_tints: (L, 3) RGB colour of each light (white when None); emissive materials (windows)
    shine with their own albedo times their `emission` and ignore the lights.
    """
    scene = rtcs.EmbreeScene()
    room_triangles, room_materials = room_meshes.concatenated()
    TriangleMesh(scene, room_triangles)
    for person in people:
        TriangleMesh(scene, person.vertices.astype(np.float32), person.faces.astype(np.int32))
    directions = camera.rays().astype(np.float32)
    origins = np.broadcast_to(np.asarray(camera.position, np.float32), directions.shape).copy()
    hit = scene.run(origins, directions, output=1)
    geometry, primitive, t = hit["geomID"], hit["primID"], hit["tfar"]
    valid = geometry >= 0
    points = origins + directions * t[:, None]
    n = len(directions)
    albedo = np.zeros((n, 3), np.float32)
    normals = np.zeros((n, 3), np.float32)

    on_room = valid & (geometry == 0)
    emission = np.zeros(n, np.float32)
    if on_room.any():
        material = room_materials[primitive[on_room]]
        idx = np.flatnonzero(on_room)
        ng = hit["Ng"][on_room]
        normals[on_room] = ng / np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-12)
        for m in np.unique(material):
            sel = idx[material == m]
            albedo[sel] = shade_material(room_meshes.materials[m], points[sel])
            emission[sel] = room_meshes.materials[m].emission
    instance = np.zeros(n, np.uint8)
    for k, person in enumerate(people, start=1):
        on_person = valid & (geometry == k)
        if not on_person.any():
            continue
        instance[on_person] = k
        corners = person.faces[primitive[on_person]]
        u, v = hit["u"][on_person, None], hit["v"][on_person, None]
        weights = (1 - u - v, u, v)
        vertex_normals = _vertex_normals(person.vertices, person.faces)
        albedo[on_person] = sum(w * person.colours[corners[:, i]] for i, w in enumerate(weights))
        interp = sum(w * vertex_normals[corners[:, i]] for i, w in enumerate(weights))
        normals[on_person] = interp / np.maximum(np.linalg.norm(interp, axis=1, keepdims=True), 1e-12)

    # normals face the camera
    flip = (normals * directions).sum(1) > 0
    normals[flip] *= -1
    tints = np.ones((len(lights), 3), np.float32) if light_tints is None else np.asarray(light_tints, np.float32)
    radiance = np.full((n, 3), ambient, np.float32) * tints.mean(0)
    strongest = int(np.argmax(light_power))
    for index, (light, power, tint) in enumerate(zip(lights, light_power, tints)):
        to_light = light[None] - points
        distance = np.linalg.norm(to_light, axis=1)
        to_light /= np.maximum(distance[:, None], 1e-6)
        diffuse = np.clip((normals * to_light).sum(1), 0, None) * power / (1.0 + distance**2)
        if index == strongest:
            lit = valid & (diffuse > 0)
            shadow_origin = (points[lit] + normals[lit] * 1e-3).astype(np.float32)
            shadow = scene.run(shadow_origin, to_light[lit].astype(np.float32), output=1)
            blocked = np.zeros(n, bool)
            blocked[np.flatnonzero(lit)] = (shadow["geomID"] >= 0) & (shadow["tfar"] < distance[lit] - 1e-2)
            diffuse = np.where(blocked, 0.25 * diffuse, diffuse)  # soft: bounce light fills shadows
        radiance += diffuse[:, None] * tint
    colour = np.where(emission[:, None] > 0, albedo * emission[:, None], albedo * radiance)
    h, w = camera.height, camera.width
    return Rendering(
        rgb=colour.reshape(h, w, 3), depth_m=np.where(valid, t, 0.0).astype(np.float32).reshape(h, w),
        instance=instance.reshape(h, w), albedo=(albedo @ np.array([0.3, 0.59, 0.11], np.float32)).reshape(h, w),
    )
