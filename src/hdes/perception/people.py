"""Person instances and their 3D position from a depth map and a person mask."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..cameras import DEFAULT_CAMERA, get_camera
from ..data.format import Intrinsics
from ..data.people import measure_people


@dataclass(frozen=True)
class Person:
    """One person in a frame. Distances in metres; camera frame x right, y down, z forward."""

    id: int
    distance_m: float  # median depth of the person's pixels
    nearest_m: float  # 5th percentile of the person's depth (robust nearest point)
    centroid_m: tuple[float, float, float]
    bearing_deg: float  # horizontal angle of the centroid from the optical axis, positive to the right
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), pixels
    pixels: int
    too_close: bool

    def to_dict(self) -> dict:
        data = asdict(self)
        data["distance_m"] = round(self.distance_m, 4)
        data["nearest_m"] = round(self.nearest_m, 4)
        data["centroid_m"] = [round(v, 4) for v in self.centroid_m]
        data["bearing_deg"] = round(self.bearing_deg, 2)
        return data


def intrinsics_for(width: int, height: int, *, intrinsics: tuple[float, float, float, float] | None = None,
                   hfov_deg: float | None = None, camera: str = DEFAULT_CAMERA) -> Intrinsics:
    """Explicit fx, fy, cx, cy; or a horizontal field of view; or a camera preset scaled to the width."""
    if intrinsics is not None and hfov_deg is not None:
        raise ValueError("give --intrinsics or --hfov, not both")
    if intrinsics is not None:
        return Intrinsics(*intrinsics)
    if hfov_deg is None:
        return get_camera(camera).intrinsics(width, height)
    if not 1 < hfov_deg < 179:
        raise ValueError(f"--hfov {hfov_deg} is not a field of view in degrees")
    f = width / 2 / math.tan(math.radians(hfov_deg) / 2)
    return Intrinsics(f, f, (width - 1) / 2, (height - 1) / 2)


def split_instances(mask: np.ndarray, depth_m: np.ndarray, *, depth_jump_m: float = 0.4,
                    min_pixels: int = 50) -> np.ndarray:
    """(H, W) bool mask -> (H, W) int32 instance ids (1..N, largest first): connected components,
    split further where neighbouring depths differ by more than depth_jump_m."""
    mask = mask.astype(bool)
    cut = np.zeros_like(mask)
    dy = np.abs(np.diff(depth_m, axis=0)) > depth_jump_m
    dx = np.abs(np.diff(depth_m, axis=1)) > depth_jump_m
    cut[1:] |= dy
    cut[:, 1:] |= dx
    count, labels = cv2.connectedComponents((mask & ~cut).astype(np.uint8), connectivity=4)
    sizes = np.bincount(labels.ravel(), minlength=count)
    sizes[0] = 0
    order = [i for i in np.argsort(-sizes) if sizes[i] >= min_pixels][:254]  # ids stay below 255 (ignore)
    remap = np.zeros(count, np.int32)
    remap[order] = np.arange(1, len(order) + 1)
    instances = remap[labels]
    # give the mask pixels on the cuts back to a neighbouring instance, so no person loses its outline
    for _ in range(2):
        leftover = mask & (instances == 0)
        if not leftover.any():
            break
        grown = cv2.dilate(instances.astype(np.uint16), np.ones((3, 3), np.uint8)).astype(np.int32)
        instances = np.where(leftover, grown, instances)
    return instances


def find_people(depth_m: np.ndarray, person_mask: np.ndarray, intrinsics: Intrinsics, *,
                warn_distance_m: float | None = None, depth_jump_m: float = 0.4, min_pixels: int = 50
                ) -> tuple[list[Person], np.ndarray]:
    """People in one frame, nearest first (ids 1..N), and the (H, W) instance map with those ids.

    depth_m (H, W) metres (0 = unknown); person_mask (H, W) bool.
    """
    instances = split_instances(person_mask, depth_m, depth_jump_m=depth_jump_m, min_pixels=min_pixels)
    measured = []
    for record in measure_people(depth_m, instances, intrinsics):
        nearest = float(np.percentile(depth_m[(instances == record.id) & (depth_m > 0)], 5))
        x, _, z = record.centroid_m
        measured.append((record.id, dict(
            distance_m=record.distance_m, nearest_m=nearest, centroid_m=record.centroid_m,
            bearing_deg=math.degrees(math.atan2(x, z)), bbox=record.bbox, pixels=record.pixels,
            too_close=warn_distance_m is not None and nearest < warn_distance_m)))
    measured.sort(key=lambda item: item[1]["distance_m"])
    remap = np.zeros(int(instances.max()) + 1, np.int32)
    people = []
    for new_id, (original, fields) in enumerate(measured, start=1):
        remap[original] = new_id
        people.append(Person(id=new_id, **fields))
    return people, remap[instances]
