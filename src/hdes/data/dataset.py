"""`RGBDPersonDataset`: frames of an hdes-format dataset as tensors for training and evaluation."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch.utils.data import Dataset

from .check import check_depth_sample
from .format import (IGNORE_LABEL, PERSON_CLASS, DatasetError, FrameRecord, frame_paths, read_depth_m, read_index, read_mask,
                     read_meta, read_rgb, read_split)
from .transforms import Transform


def instance_to_labels(instance: np.ndarray) -> np.ndarray:
    """Instance mask (0 background, k person k, 255 ignore) -> class labels (0, 1, 255)."""
    return np.where(instance == IGNORE_LABEL, IGNORE_LABEL, (instance > 0).astype(np.uint8) * PERSON_CLASS)


def _check_batchable(root: Path, records: list, transform) -> None:
    """Frames of several sizes cannot be stacked into a batch unless a Transform resizes or crops them."""
    sizes = sorted({f"{r.width}x{r.height}" for r in records})
    fixed = isinstance(transform, Transform) and (transform.config.resize or transform.config.crop)
    if len(sizes) > 1 and (transform is None or isinstance(transform, Transform)) and not fixed:
        raise DatasetError(f"{root}: frames of {len(sizes)} sizes ({', '.join(sizes[:3])}) cannot be batched at "
                           f"native size; pass --resize HxW (e.g. --resize 240x320)")


def as_sample(rgb: np.ndarray, depth_m: np.ndarray, instance: np.ndarray, intrinsics: tuple[float, ...],
              frame: str) -> dict:
    """rgb (H, W, 3) uint8, depth (H, W) m, instance (H, W) uint8 -> the tensor dict of a dataset item."""
    return {
        "image": torch.from_numpy(rgb).permute(2, 0, 1).float() / 255.0,
        "depth": torch.from_numpy(depth_m)[None],
        "labels": torch.from_numpy(instance_to_labels(instance)).long(),
        "instance": torch.from_numpy(instance).long(),
        "intrinsics": torch.tensor(intrinsics, dtype=torch.float32),
        "frame": frame,
    }


def decode_sample(root: Path, record: FrameRecord) -> dict:
    """A frame's PNGs decoded into the tensor dict of a dataset item."""
    paths = frame_paths(root, record.frame)
    return as_sample(read_rgb(paths["rgb"]), read_depth_m(paths["depth"]), read_mask(paths["mask"]),
                     record.intrinsics.as_tuple(), record.frame)


class RGBDPersonDataset(Dataset):
    """One split of a dataset in the hdes format.

    Each item: image (3, H, W) float in [0, 1], depth (1, H, W) metres (0 = invalid), labels
    (H, W) long (0 background, 1 person, 255 ignore), instance (H, W) long, intrinsics (4,)
    (fx, fy, cx, cy px), frame (str). `transform` maps that dict to another.

    Opening a split reads a sample of its depth maps and refuses wrong units (metres, centimetres,
    0.1 mm: anything beyond the dataset's max_depth_m) with the line `hdes data check` prints.
    cache_size (H, W): read frames from the dataset's memory-mapped cache at that size
    (`hdes.data.frame_cache`, built on first use) instead of decoding PNGs.
    """

    def __init__(self, root: str | Path, split: str | None = "train",
                 transform: Callable[[dict], dict] | None = None, cache_size: tuple[int, int] | None = None):
        self.root = Path(root)
        self.meta = read_meta(self.root)
        records = read_index(self.root)
        if split is not None:
            wanted = set(read_split(self.root, split))
            records = [r for r in records if r.frame in wanted]
        check_depth_sample(self.root, self.meta, records)
        self.records = records
        self.transform = transform
        self.cache = None
        if cache_size is not None:
            from .frame_cache import open_frame_cache

            self.cache = open_frame_cache(self.root, cache_size)
        else:
            _check_batchable(self.root, records, transform)

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, index: int) -> dict:
        record = self.records[index]
        if self.cache is not None:
            sample = as_sample(*self.cache.arrays_of(record.frame), record.frame)
        else:
            sample = decode_sample(self.root, record)
        return self.transform(sample) if self.transform else sample
