"""Person instances and their 3D position from a depth map and a person mask."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.ndimage import find_objects

from ..cameras import DEFAULT_CAMERA, get_camera
from ..data.format import Intrinsics
from .boxes import inside_larger


@dataclass(frozen=True)
class Person:
    """One person in a frame. Distances in metres; camera frame x right, y down, z forward.

    `find_people` fills the measured fields from the network alone; `Perception` adds the fused
    distance (network, ground plane, height prior) and the track fields.
    """

    id: int  # 1..N in this frame, nearest first
    distance_m: float  # median depth of the person (fused and smoothed over the track once tracked)
    nearest_m: float  # 5th percentile of the person's predicted depth (robust nearest point)
    centroid_m: tuple[float, float, float]  # 3D centroid of the person's pixels (its ray at the fused distance)
    bearing_deg: float  # horizontal angle of the centroid from the optical axis, positive to the right
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), frame pixels
    pixels: int  # area of the person's mask in frame pixels
    too_close: bool
    distance_raw_m: float  # this frame's distance, before smoothing over the track
    distance_sources_m: dict[str, float | None] = field(default_factory=dict)  # each source's estimate
    distance_sources: tuple[str, ...] = ("network",)  # the sources fused into distance_raw_m
    track_id: int | None = None
    radial_velocity_mps: float | None = None  # rate of change of distance_m; negative = approaching
    time_to_contact_s: float | None = None  # distance_m / -radial_velocity_mps while approaching
    track_age_frames: int = 0
    foot_px: tuple[float, float] = (0.0, 0.0)  # lowest point of the mask (x, y), frame pixels; not in JSON
    score: float = 1.0  # mean person probability over the person's pixels; not in JSON

    def to_dict(self) -> dict:
        """The JSON-lines record of this person (metres, degrees, seconds; rounded)."""
        r = lambda value, digits=4: None if value is None else round(float(value), digits)  # noqa: E731
        return {"id": self.id, "track_id": self.track_id, "distance_m": r(self.distance_m),
                "distance_raw_m": r(self.distance_raw_m),
                "distance_sources_m": {k: r(v) for k, v in self.distance_sources_m.items()},
                "distance_sources": list(self.distance_sources),
                "nearest_m": r(self.nearest_m), "centroid_m": [r(v) for v in self.centroid_m],
                "bearing_deg": r(self.bearing_deg, 2), "radial_velocity_mps": r(self.radial_velocity_mps, 3),
                "time_to_contact_s": r(self.time_to_contact_s, 2), "track_age_frames": self.track_age_frames,
                "bbox": list(self.bbox), "pixels": self.pixels, "too_close": self.too_close}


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


@dataclass(frozen=True)
class PeopleConfig:
    """How a frame's person mask becomes people. Defaults measured on synthetic clips with the
    shipped weights (benchmarks/tracking_fusion.py; docs/BENCHMARKS.md "Tracking and fused distances")."""

    depth_jump_m: float = 0.4  # neighbours whose depths differ more (more beyond 2.5 m) are different people
    min_pixels: int = 50  # frame pixels: smaller blobs are mask noise
    # the longer side of a person's box in metres at its distance; shorter blobs not cut by the image
    # border are dropped: 73 % of the false people of the weak shipped masks, 1 % of the true ones
    min_extent_m: float = 0.5
    # parts of one person that the mask or a depth jump broke apart (head, torso, legs) are joined when
    # they overlap horizontally by join_min_overlap of the narrower part (0: touching is enough, as a
    # leg in mid-stride beside the torso is), lie at most join_gap of the image height apart, have mean
    # depths within join_depth_ratio (legs blend with the floor: up to 40 % nearer than the torso at the
    # model's resolution), and their joint box still fits one person (max_person_m long,
    # max_person_width_m wide). Chosen on the development clips (docs/BENCHMARKS.md)
    join_min_overlap: float = 0.0
    join_gap: float = 0.1
    join_depth_ratio: float = 0.45
    max_person_m: float = 2.2
    max_person_width_m: float = 1.0
    # two people side by side at one depth make one blob with two heads: a blob at least pair_min_width_m
    # wide is cut at the column between two head tops when the mask's top edge drops at least
    # pair_head_drop_m between them (to the shoulders), the tops lie pair_head_gap_m apart, and the mask
    # around each top reaches down pair_min_height of the blob's height (a raised hand's ends at the shoulder)
    pair_min_width_m: float = 0.7
    pair_head_drop_m: float = 0.15
    pair_head_gap_m: float = 0.3
    pair_min_height: float = 0.5
    # a person whose box lies at least piece_min_inside (intersection over its own area) within a larger
    # person's box is a piece of that person, not a person: the mask's pixels between an arm and the
    # torso carry the wall's depth, so a depth jump parts them from the body. They were 127 of the 140
    # false people on the development clips and the demo clip with stage 15 (187 of 198 with stage 17)
    piece_min_inside: float = 0.5


def split_instances(mask: np.ndarray, depth_m: np.ndarray, k: Intrinsics, config: PeopleConfig = PeopleConfig(),
                    *, min_pixels: int | None = None) -> np.ndarray:
    """(h, w) bool mask -> (h, w) int32 instance ids (1..N, largest first): connected components,
    split further where neighbouring depths differ by more than config.depth_jump_m (more beyond
    2.5 m: depth_jump_m * depth / 2.5) and between the heads of two people side by side, parts of
    one person joined again (`PeopleConfig`).

    k: intrinsics at the mask's resolution; min_pixels (default config.min_pixels) counts mask pixels.
    Gaps of a few percent of the image height (a mask broken at the neck or the waist) are bridged
    first, so that one person stays one instance; only mask pixels get an id.
    """
    mask = mask.astype(bool)
    cut = np.zeros_like(mask)
    # the jump that separates two people grows with distance, like the depth error: depth_jump_m up to 2.5 m
    jump = config.depth_jump_m * np.maximum(1.0, depth_m / 2.5)
    dy = np.abs(np.diff(depth_m, axis=0)) > np.minimum(jump[1:], jump[:-1])
    dx = np.abs(np.diff(depth_m, axis=1)) > np.minimum(jump[:, 1:], jump[:, :-1])
    cut[1:] |= dy
    cut[:, 1:] |= dx
    h, w = mask.shape
    kernel = np.ones((2 * max(1, round(0.04 * h)) + 1, 2 * max(1, round(0.015 * w)) + 1), np.uint8)
    bridged = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)
    regions_count, regions = cv2.connectedComponents(bridged.astype(np.uint8), connectivity=4)
    sides = _pair_sides(regions, regions_count, mask, depth_m, k, config)
    cut[:, 1:] |= (sides[:, 1:] != sides[:, :-1]) & (sides[:, :-1] > 0)  # between two heads: a cut like a depth jump
    count, labels = cv2.connectedComponents((bridged & ~cut).astype(np.uint8), connectivity=4)
    labels[~mask] = 0
    labels = _join_parts(labels, count, depth_m, k, config, sides)
    sizes = np.bincount(labels.ravel(), minlength=count)
    sizes[0] = 0
    smallest = config.min_pixels if min_pixels is None else min_pixels
    order = [i for i in np.argsort(-sizes) if sizes[i] >= smallest][:254]  # ids stay below 255 (ignore)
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


def _join_parts(labels: np.ndarray, count: int, depth_m: np.ndarray, k: Intrinsics, config: PeopleConfig,
                sides: np.ndarray) -> np.ndarray:
    """Join the parts of one person (`PeopleConfig`'s join rule), nearest pairs first, each join
    checked against the joint part's box and mean depth, never across the two sides of a pair
    (`_pair_sides`). Returns labels with each part's id replaced by its group's."""
    if count > 64:  # a noisy mask: leave it as it is
        return labels
    slices = find_objects(labels, max_label=count - 1)
    side_of = np.zeros(count, np.int64)  # each part's side of a pair, 0: none
    side_of[labels[labels > 0]] = sides[labels > 0]
    group_sides = [{int(v)} - {0} for v in side_of]
    valid = (labels > 0) & (depth_m > 0)
    n = np.bincount(labels[valid], minlength=count).astype(np.float64)
    depth_sum = np.bincount(labels[valid], weights=depth_m[valid], minlength=count)
    boxes = np.zeros((count, 4))  # y0, y1, x0, x1 (exclusive) per group
    for i, box in enumerate(slices, start=1):
        if box is not None:
            boxes[i] = box[0].start, box[0].stop, box[1].start, box[1].stop
    group = np.arange(count)
    max_gap = config.join_gap * labels.shape[0]

    def root(i: int) -> int:
        while group[i] != i:
            i = group[i]
        return i

    def joinable(a: int, b: int) -> bool:
        joint = group_sides[a] | group_sides[b]
        if len({side // 2 for side in joint}) < len(joint):  # both sides of one pair
            return False
        (ay0, ay1, ax0, ax1), (by0, by1, bx0, bx1) = boxes[a], boxes[b]
        overlap = min(ax1, bx1) - max(ax0, bx0)
        za, zb = depth_sum[a] / n[a], depth_sum[b] / n[b]
        if (overlap < config.join_min_overlap * min(ax1 - ax0, bx1 - bx0)
                or max(ay0, by0) - min(ay1, by1) > max_gap
                or abs(za - zb) > config.join_depth_ratio * min(za, zb)):
            return False
        z = (depth_sum[a] + depth_sum[b]) / (n[a] + n[b])
        tall = (max(ay1, by1) - min(ay0, by0)) * z / k.fy
        wide = (max(ax1, bx1) - min(ax0, bx0)) * z / k.fx
        return max(tall, wide) <= config.max_person_m and min(tall, wide) <= config.max_person_width_m

    parts = [i for i in range(1, count) if slices[i - 1] is not None and n[i]]
    gaps = sorted((max(boxes[a][0], boxes[b][0]) - min(boxes[a][1], boxes[b][1]), a, b)
                  for j, a in enumerate(parts) for b in parts[j + 1:])
    for _, a, b in gaps:
        a, b = root(a), root(b)
        if a != b and joinable(a, b):
            group[b] = a
            group_sides[a] |= group_sides[b]
            n[a] += n[b]
            depth_sum[a] += depth_sum[b]
            boxes[a] = (min(boxes[a][0], boxes[b][0]), max(boxes[a][1], boxes[b][1]),
                        min(boxes[a][2], boxes[b][2]), max(boxes[a][3], boxes[b][3]))
    return np.array([root(i) for i in range(count)], np.int32)[labels]


def _pair_sides(regions: np.ndarray, count: int, mask: np.ndarray, depth_m: np.ndarray, k: Intrinsics,
                config: PeopleConfig) -> np.ndarray:
    """(h, w) int64: 2 r and 2 r + 1 left and right of the column between two heads in each region r
    (a connected part of the bridged mask) whose mask is two people side by side (`PeopleConfig`'s pair
    rule), 0 elsewhere. Measured on the whole region's mask, so that heads a depth jump parts from the
    body still count."""
    sides = np.zeros(regions.shape, np.int64)
    if count > 64:  # a noisy mask: leave it as it is
        return sides
    valid = (regions > 0) & mask & (depth_m > 0)
    n = np.bincount(regions[valid], minlength=count)
    depth_sum = np.bincount(regions[valid], weights=depth_m[valid], minlength=count)
    for r, box in enumerate(find_objects(regions, max_label=count - 1), start=1):
        if box is None or not n[r]:
            continue
        z = depth_sum[r] / n[r]
        region = regions[box] == r
        part = region & mask[box]
        height, width = part.shape
        if width * z / k.fx < config.pair_min_width_m:
            continue
        filled = part.any(axis=0)
        top = np.where(filled, part.argmax(axis=0), height).astype(np.float64)
        bottom = np.where(filled, height - part[::-1].argmax(axis=0), 0)
        gap = max(1, round(config.pair_head_gap_m / 2 * k.fx / z))  # each head at least half the gap from the cut
        cuts = np.arange(gap, width - gap)
        if not len(cuts):
            continue
        left_top, right_top = np.minimum.accumulate(top), np.minimum.accumulate(top[::-1])[::-1]
        drop = np.where(filled[cuts], top[cuts] - np.maximum(left_top[cuts - gap], right_top[cuts + gap]), -np.inf)
        needed = config.pair_head_drop_m * k.fy / z
        run = np.cumsum(np.r_[True, drop[1:] != drop[:-1]]) - 1  # stretches of equal drop
        middle = (np.bincount(run, weights=cuts) / np.bincount(run))[run]
        order = np.lexsort((np.abs(cuts - middle), -drop))  # deepest first, each stretch from its middle
        for cut in cuts[order][:int(np.sum(drop >= needed))]:
            heads = (int(np.argmin(top[:cut - gap + 1])), cut + gap + int(np.argmin(top[cut + gap:])))
            # a person's head stands on a body: the columns around each head reach far down (a hand's do not)
            if all(bottom[max(0, c - gap):c + gap + 1].max() - top[c] >= config.pair_min_height * height for c in heads):
                break
        else:
            continue
        sides[box][region] = 2 * r + (np.nonzero(region)[1] >= cut)  # 2 r left of the cut, 2 r + 1 right
    return sides


def find_people(depth_m: np.ndarray, person_mask: np.ndarray, intrinsics: Intrinsics, *,
                person_prob: np.ndarray | None = None, frame_hw: tuple[int, int] | None = None,
                warn_distance_m: float | None = None, config: PeopleConfig = PeopleConfig()
                ) -> tuple[list[Person], np.ndarray]:
    """People in one frame, nearest first (ids 1..N), and the (h, w) instance map with those ids.

    depth_m (h, w) metres (0 = unknown), person_mask (h, w) bool and person_prob (h, w) in [0, 1]
    (each person's score is its mean; 1 without it), at any resolution (the model's); intrinsics
    and frame_hw (default (h, w)) are the frame's: boxes, pixels and foot points come back in frame
    pixels. All people are measured in one labelled pass; `PeopleConfig` says what is a person.
    """
    h, w = depth_m.shape
    frame_h, frame_w = frame_hw or (h, w)
    sy, sx = frame_h / h, frame_w / w
    k = intrinsics.scaled(1 / sx, 1 / sy)
    instances = split_instances(person_mask, depth_m, k, config,
                                min_pixels=max(1, round(config.min_pixels / (sx * sy))))
    count = int(instances.max())
    if count == 0:
        return [], instances
    labels = instances.ravel()
    z = depth_m.ravel().astype(np.float64)
    valid = (labels > 0) & (z > 0)
    lab, z = labels[valid], z[valid]
    rows, cols = np.divmod(np.flatnonzero(valid), w)
    n = np.bincount(lab, minlength=count + 1)
    area = np.bincount(labels, minlength=count + 1)
    sums = [np.bincount(lab, weights=v, minlength=count + 1) for v in
            ((cols - k.cx) * z / k.fx, (rows - k.cy) * z / k.fy, z)]
    score = (np.bincount(labels, weights=person_prob.ravel(), minlength=count + 1) / np.maximum(area, 1)
             if person_prob is not None else np.ones(count + 1))
    quantile = _grouped_quantiles(lab, z, count)

    measured = []
    for i, box in enumerate(find_objects(instances), start=1):
        if box is None or n[i] == 0:
            continue
        centroid = tuple(float(total[i] / n[i]) for total in sums)
        distance, nearest = quantile(i, 0.5), quantile(i, 0.05)
        extent_m = max((box[0].stop - box[0].start) * distance / k.fy, (box[1].stop - box[1].start) * distance / k.fx)
        cut = box[0].start == 0 or box[1].start == 0 or box[0].stop == h or box[1].stop == w
        if extent_m < config.min_extent_m and not cut:
            continue
        measured.append((i, dict(
            distance_m=distance, distance_raw_m=distance, distance_sources_m={"network": distance},
            nearest_m=nearest, centroid_m=centroid, bearing_deg=math.degrees(math.atan2(centroid[0], centroid[2])),
            bbox=(int(round(box[1].start * sx)), int(round(box[0].start * sy)), int(round(box[1].stop * sx)),
                  int(round(box[0].stop * sy))),
            pixels=int(round(area[i] * sx * sy)), foot_px=foot_point(instances, i, box, sx, sy),
            score=float(score[i]), too_close=warn_distance_m is not None and nearest < warn_distance_m)))
    if measured:
        pieces = inside_larger(np.array([fields["bbox"] for _, fields in measured], np.float64), config.piece_min_inside)
        measured = [item for item, piece in zip(measured, pieces) if not piece]
    measured.sort(key=lambda item: item[1]["distance_m"])
    remap = np.zeros(count + 1, np.int32)
    people = []
    for new_id, (original, fields) in enumerate(measured, start=1):
        remap[original] = new_id
        people.append(Person(id=new_id, **fields))
    return people, remap[instances]


def foot_point(instances: np.ndarray, i: int, box: tuple[slice, slice], sx: float = 1.0, sy: float = 1.0
               ) -> tuple[float, float]:
    """The lowest point (x, y) of instance i, whose box (rows, columns) is `box`: the mean column of
    its bottom row's pixels, at that row's lower edge; in the pixels of a frame sx, sy times the
    instance map's size (pixel centres at integers)."""
    bottom = instances[box[0].stop - 1, box[1]] == i
    foot_col = box[1].start + float(np.flatnonzero(bottom).mean())
    return (foot_col + 0.5) * sx - 0.5, box[0].stop * sy - 0.5


def _grouped_quantiles(labels: np.ndarray, values: np.ndarray, count: int):
    """quantile(i, q): the q-quantile of values[labels == i] (linear interpolation), for i in 1..count
    with at least one value; one sort for all labels."""
    n = np.bincount(labels, minlength=count + 1)
    ordered = values[np.lexsort((values, labels))]  # grouped by label, ascending within each
    starts = np.concatenate([[0], np.cumsum(n)[:-1]])

    def quantile(i: int, q: float) -> float:
        position = starts[i] + q * (n[i] - 1)
        low = int(position)
        high = min(low + 1, starts[i] + n[i] - 1)
        return float(ordered[low] + (position - low) * (ordered[high] - ordered[low]))

    return quantile


def detect_people(predictor, rgb: np.ndarray, *, intrinsics: tuple[float, float, float, float] | None = None,
                  hfov_deg: float | None = None, camera: str = DEFAULT_CAMERA,
                  warn_distance_m: float | None = None) -> list[Person]:
    """The people in one (H, W, 3) uint8 RGB frame with a `hdes.Predictor`, nearest first (network
    distances only; `hdes.perception.Perception` adds geometry, fusion and tracking over frames)."""
    camera_k = intrinsics_for(rgb.shape[1], rgb.shape[0], intrinsics=intrinsics, hfov_deg=hfov_deg, camera=camera)
    prediction = predictor.predict(rgb, intrinsics=camera_k)
    people, _ = find_people(prediction.depth_m, prediction.person_mask, camera_k, person_prob=prediction.person_prob,
                            frame_hw=prediction.frame_hw, warn_distance_m=warn_distance_m)
    return people
