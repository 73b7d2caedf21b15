"""A dataset's frames decoded once, resized to the training size, in memory-mapped arrays.

Long CPU training runs read every frame many times; decoding three PNGs per frame and resizing
it costs 7-26 % of a step (benchmarks/data_loading_speed.py). `hdes train --frame-cache` reads
from DATA/cache/HxW/ instead:

    rgb.npy (N, H, W, 3) uint8, depth_mm.npy (N, H, W) uint16, instance.npy (N, H, W) uint8,
    intrinsics.npy (N, 4) float32 (fx, fy, cx, cy px at H x W), meta.json (frames, fingerprint)

Rows follow index.jsonl. The resize is `transforms.resize`, the one the training transform
applies, so a cached sample equals a decoded-and-resized one (the image to 1/255). meta.json is
written last and names the index it was built from: a cache of another index is rebuilt.
"""

from __future__ import annotations

import hashlib
import json
from contextlib import ExitStack
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .format import DEPTH_SCALE_MM, atomic_path, depth_to_png, read_index, write_text

ARRAYS = {"rgb": (np.uint8, (3,)), "depth_mm": (np.uint16, ()), "instance": (np.uint8, ()),
          "intrinsics": (np.float32, None)}


def cache_folder(root: Path, size: tuple[int, int]) -> Path:
    return Path(root) / "cache" / f"{size[0]}x{size[1]}"


def _fingerprint(root: Path) -> str:
    return hashlib.sha1((Path(root) / "index.jsonl").read_bytes()).hexdigest()


class FrameCache:
    """The cached arrays of one dataset at one size (H, W), opened read-only (memory-mapped)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.meta = json.loads((self.folder / "meta.json").read_text())
        self.row = {frame: i for i, frame in enumerate(self.meta["frames"])}
        self.arrays = {name: np.load(self.folder / f"{name}.npy", mmap_mode="r") for name in ARRAYS}

    def arrays_of(self, frame: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, ...]]:
        """rgb (H, W, 3) uint8, depth (H, W) float32 m, instance (H, W) uint8, intrinsics (fx, fy, cx, cy)."""
        i = self.row[frame]
        a = self.arrays
        depth_m = a["depth_mm"][i].astype(np.float32) / DEPTH_SCALE_MM
        return np.array(a["rgb"][i]), depth_m, np.array(a["instance"][i]), tuple(a["intrinsics"][i].tolist())


def open_frame_cache(root: Path, size: tuple[int, int], progress: bool = True) -> FrameCache:
    """The cache of the dataset in `root` (all its frames) at `size` (H, W), built first when it is
    missing or was built from another index.jsonl."""
    from .dataset import decode_sample
    from .transforms import resize

    folder = cache_folder(root, size)
    fingerprint = _fingerprint(root)
    meta_path = folder / "meta.json"
    if meta_path.is_file() and json.loads(meta_path.read_text()).get("fingerprint") == fingerprint:
        return FrameCache(folder)
    meta_path.unlink(missing_ok=True)
    records = read_index(root)
    count = len(records)
    height, width = size
    with ExitStack() as published:  # every array file appears complete, or none on an error
        arrays = {}
        for name, (dtype, channels) in ARRAYS.items():
            shape = (count, 4) if channels is None else (count, height, width, *channels)
            tmp = published.enter_context(atomic_path(folder / f"{name}.npy", ".npy"))
            arrays[name] = np.lib.format.open_memmap(tmp, mode="w+", dtype=dtype, shape=shape)
        for i, record in enumerate(tqdm(records, desc=f"caching {root} at {height}x{width}", unit="frame",
                                        disable=None if progress else True)):
            sample = decode_sample(root, record)
            if tuple(sample["image"].shape[-2:]) != size:
                sample = resize(sample, size)
            arrays["rgb"][i] = (sample["image"].permute(1, 2, 0).numpy() * 255.0 + 0.5).astype(np.uint8)
            arrays["depth_mm"][i] = depth_to_png(sample["depth"][0].numpy())
            arrays["instance"][i] = sample["instance"].numpy().astype(np.uint8)
            arrays["intrinsics"][i] = sample["intrinsics"].numpy()
        for array in arrays.values():
            array.flush()
    write_text(meta_path, json.dumps({"frames": [r.frame for r in records], "size": list(size),
                                      "fingerprint": fingerprint}) + "\n")
    return FrameCache(folder)
