"""Per-person ground truth from a depth map and an instance mask."""

from __future__ import annotations

import numpy as np

from .format import IGNORE_LABEL, Intrinsics, PersonRecord


def measure_people(depth_m: np.ndarray, instance: np.ndarray, intrinsics: Intrinsics) -> tuple[PersonRecord, ...]:
    """One record per instance id with valid depth: median depth (m), 3D centroid of its pixels
    in the camera frame (x right, y down, z forward, m), visible pixels and bounding box."""
    k = intrinsics
    records = []
    for pid in sorted(int(i) for i in np.unique(instance) if i not in (0, IGNORE_LABEL)):
        rows, cols = np.nonzero((instance == pid) & (depth_m > 0))
        if len(rows) == 0:
            continue
        z = depth_m[rows, cols].astype(np.float64)
        centroid = (float(((cols - k.cx) * z / k.fx).mean()), float(((rows - k.cy) * z / k.fy).mean()),
                    float(z.mean()))
        all_rows, all_cols = np.nonzero(instance == pid)
        records.append(PersonRecord(pid, float(np.median(z)), centroid, int(len(all_rows)),
                                    (int(all_cols.min()), int(all_rows.min()),
                                     int(all_cols.max()) + 1, int(all_rows.max()) + 1)))
    return tuple(records)
