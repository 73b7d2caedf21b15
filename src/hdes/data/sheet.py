"""`hdes data show`: a contact sheet of RGB | depth | mask for frames of a dataset."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..visualize import colorize_depth, grid, overlay_instances
from .format import (MAX_DEPTH_M, frame_paths, read_depth_m, read_index, read_mask, read_meta, read_rgb,
                     write_image)


def contact_sheet(root: Path, n: int = 16, *, columns: int = 2, seed: int = 0) -> np.ndarray:
    """Sheet of `n` frames spread evenly over the dataset, `columns` triplets per row."""
    meta = read_meta(root)
    records = read_index(root)
    if not records:
        raise ValueError(f"{root}: the dataset has no frames")
    picks = np.linspace(0, len(records) - 1, min(n, len(records))).round().astype(int)
    max_depth = float(meta.get("max_depth_m", MAX_DEPTH_M))
    triplets = []
    for i in picks:
        paths = frame_paths(root, records[i].frame)
        rgb = read_rgb(paths["rgb"])
        mask = read_mask(paths["mask"])
        triplets.append([rgb, colorize_depth(read_depth_m(paths["depth"]), max_depth), overlay_instances(rgb, mask)])
    rows = [sum(triplets[k:k + columns], []) for k in range(0, len(triplets), columns)]
    return grid(rows, labels=["RGB", "depth", "mask"] * min(columns, len(triplets)))


def write_contact_sheet(root: Path, out: Path, n: int = 16, columns: int = 2) -> Path:
    """The sheet as PNG, or JPEG (quality 85) when `out` ends in .jpg or .jpeg."""
    write_image(out, contact_sheet(root, n, columns=columns))
    return Path(out)
