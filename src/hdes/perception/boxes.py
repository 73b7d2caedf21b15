"""Axis-aligned boxes (x0, y0, x1, y1, pixels, x1 and y1 exclusive): overlaps between them."""

from __future__ import annotations

import numpy as np


def intersections(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 4) and (M, 4) boxes -> (N, M) areas of their intersections (pixels^2)."""
    w = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    h = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)


def areas(boxes: np.ndarray) -> np.ndarray:
    """(N, 4) boxes -> (N,) areas (pixels^2)."""
    return (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 4) and (M, 4) boxes -> (N, M) intersection over union."""
    inter = intersections(a, b)
    union = areas(a)[:, None] + areas(b)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0)


def inside_larger(boxes: np.ndarray, min_inside: float) -> np.ndarray:
    """(N,) bool: which of the (N, 4) boxes lie at least min_inside (intersection over their own
    area) within a larger one of them."""
    size = areas(boxes)
    inside = intersections(boxes, boxes) / np.maximum(size, 1e-9)[:, None]
    return ((inside >= min_inside) & (size[None, :] > size[:, None])).any(axis=1)
