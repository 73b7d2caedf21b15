"""Pictures: colourised depth, instance-mask overlays and image grids (uint8 RGB arrays)."""

from __future__ import annotations

import cv2
import numpy as np
from PIL import Image, ImageDraw

from .data.format import MAX_DEPTH_M

#: distinct colours for person instances 1..N (index 0 unused)
INSTANCE_COLOURS = np.array([(0, 0, 0), (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200),
                             (245, 130, 48), (145, 30, 180), (70, 240, 240), (240, 50, 230), (210, 245, 60)],
                            np.uint8)


def _turbo(x: np.ndarray) -> np.ndarray:
    """Polynomial approximation of the Turbo colormap (A. Mikhailov, 2019); x in [0, 1]."""
    x = np.clip(x, 0.0, 1.0)[..., None]
    coeffs = np.array([
        [0.13572138, 0.09140261, 0.10667330], [4.61539260, 2.19418839, 12.64194608],
        [-42.66032258, 4.84296658, -60.58204836], [132.13108234, -14.18503333, 110.36276771],
        [-152.94239396, 4.27729857, -89.90310912], [59.28637943, 2.82956604, 27.34824973],
    ])
    rgb = sum(coeffs[k] * x**k for k in range(6))
    return (np.clip(rgb, 0, 1) * 255).astype(np.uint8)


#: Turbo at 256 levels, near (index 255) red, far (index 1) blue; index 0 is black (invalid depth)
DEPTH_COLOURS = np.concatenate([np.zeros((1, 3), np.uint8), _turbo(np.linspace(0.0, 1.0, 255))])
_CYCLE = len(INSTANCE_COLOURS) - 1  # instance colours, reused in turn
_GREY = len(INSTANCE_COLOURS)  # the overlay colour index of 255 (ignore)
_OVERLAY_COLOURS = np.concatenate([INSTANCE_COLOURS, [(128, 128, 128)]]).astype(np.uint8)


def colorize_depth(depth_m: np.ndarray, max_depth_m: float = MAX_DEPTH_M) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 in 255 Turbo levels, near = red, far = blue; 0 (invalid,
    NaN or negative) is black."""
    depth = np.asarray(depth_m, np.float32)
    valid = depth > 0
    level = np.clip(1.0 + 254.0 * (1.0 - depth / max_depth_m), 1.0, 255.0)
    return DEPTH_COLOURS[np.where(valid, np.rint(level), 0).astype(np.uint8)]


def _cycled(ids):
    """Instance ids >= 1 -> instance colour indices 1.._CYCLE, reused in turn (ints or arrays)."""
    return (ids - 1) % _CYCLE + 1


def overlay_colour_index(instance: np.ndarray) -> np.ndarray:
    """(H, W) instance ids -> indices into the overlay colours: 0 background, 1..9 instance colours
    (cycling), 10 grey for 255 (ignore)."""
    ids = np.asarray(instance).astype(np.int64)
    return np.where(ids == 255, _GREY, np.where(ids > 0, _cycled(ids), 0)).astype(np.uint8)


def overlay_instances(rgb: np.ndarray, instance: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """Blend instance colours over an (H, W, 3) uint8 RGB image where instance > 0 (255 = ignore,
    shown grey); instance (h, w) ids at any resolution, brought to (H, W) nearest-neighbour."""
    h, w = rgb.shape[:2]
    index = overlay_colour_index(instance)
    colour, mask = _OVERLAY_COLOURS[index], (index > 0).astype(np.uint8)
    if index.shape != (h, w):  # colour the small map, then upsample: cheaper than per frame pixel
        colour = cv2.resize(colour, (w, h), interpolation=cv2.INTER_NEAREST)
        mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_NEAREST)
    blended = cv2.addWeighted(rgb, 1.0 - alpha, colour, alpha, 0.0)
    return cv2.copyTo(blended, mask, rgb.copy())


def grid(rows: list[list[np.ndarray]], labels: list[str] | None = None, pad: int = 2) -> np.ndarray:
    """Tile equally sized (H, W, 3) uint8 panels row by row; optional column labels on top."""
    h, w = rows[0][0].shape[:2]
    label_h = 14 if labels else 0
    cols = max(len(r) for r in rows)
    sheet = np.full((label_h + len(rows) * (h + pad) + pad, cols * (w + pad) + pad, 3), 255, np.uint8)
    for r, row in enumerate(rows):
        for c, panel in enumerate(row):
            if panel.shape[:2] != (h, w):
                panel = np.array(Image.fromarray(panel).resize((w, h), Image.NEAREST))
            y, x = label_h + pad + r * (h + pad), pad + c * (w + pad)
            sheet[y:y + h, x:x + w] = panel
    if labels:
        image = Image.fromarray(sheet)
        draw = ImageDraw.Draw(image)
        for c, label in enumerate(labels):
            draw.text((pad + c * (w + pad) + 3, 1), label, fill=(0, 0, 0))
        sheet = np.array(image)
    return sheet


def annotate(rgb: np.ndarray, depth_m: np.ndarray, instances: np.ndarray, people, fps: float | None = None,
             max_depth_m: float = MAX_DEPTH_M) -> np.ndarray:
    """RGB with person masks, boxes, track ids, distances and warnings | colourised depth.

    rgb (H, W, 3) uint8; depth_m (h, w) metres and instances (h, w) int ids (= Person.id) at any
    resolution (the model's; brought to (H, W) here); people: `hdes.perception.people.Person`s with
    boxes in frame pixels. Returns (H, 2W, 3) uint8 RGB.
    """
    h, w = rgb.shape[:2]
    colour_of = np.zeros(max(int(instances.max()), max((p.id for p in people), default=0)) + 1, np.int64)
    for person in people:  # a person keeps its colour over frames: the track's
        colour_of[person.id] = _cycled(person.track_id or person.id)
    left = overlay_instances(rgb, colour_of[instances])
    right = cv2.resize(colorize_depth(depth_m, max_depth_m), (w, h), interpolation=cv2.INTER_NEAREST)
    scale = max(0.35, h / 600)
    for person in people:
        x0, y0, x1, y1 = person.bbox
        colour = (255, 0, 0) if person.too_close else tuple(int(c) for c in INSTANCE_COLOURS[colour_of[person.id]])
        for panel in (left, right):
            cv2.rectangle(panel, (x0, y0), (x1 - 1, y1 - 1), colour, 2 if person.too_close else 1)
        name = f"#{person.track_id}" if person.track_id is not None else f"{person.id}:"
        label = f"{name} {person.distance_m:.2f} m"
        if person.time_to_contact_s is not None:
            label += f" {person.radial_velocity_mps:+.1f} m/s {person.time_to_contact_s:.1f} s"
        if person.too_close:
            label += " TOO CLOSE" if person.time_to_contact_s is None else " APPROACHING"
        for thickness, ink in ((3, (0, 0, 0)), (1, colour)):
            cv2.putText(left, label, (x0, max(12, y0 - 4)), cv2.FONT_HERSHEY_SIMPLEX, scale, ink, thickness,
                        cv2.LINE_AA)
    if fps is not None:
        cv2.putText(left, f"{fps:.1f} FPS", (4, h - 6), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return np.concatenate([left, right], axis=1)
