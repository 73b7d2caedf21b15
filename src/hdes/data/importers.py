"""`hdes data import`: bring CAD-60, CAD-120, EPFL RGB-D or the authors' prepared layout into
the hdes format.

Raw layouts read:
- cad60 / cad120: one folder per sequence (any depth below RAW) holding RGB_<n>.png and
  Depth_<n>.png.
- epfl: per sequence, RGB and depth frames paired by frame number; an image is RGB if its
  name or folder says rgb/color, depth if it says depth (rgb000123.png + depth000123.png,
  or rgb/000123.png + depth/000123.png).
- released: the HDES-Net code's {Train,Test}/{RGB,Depth,Semantic_label}/<name>; its split
  is kept and the label map gives the person masks.
Frames without person masks get an all-ignore (255) mask until `hdes data label` fills it.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from ..cameras import CAMERAS, Camera
from .check import check_depth_units
from .format import (FORMAT, IGNORE_LABEL, MAX_DEPTH_M, DatasetError, FrameRecord, Intrinsics, frame_paths, read_png,
                     read_rgb, write_png, write_text)
from .splits import finalize

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg"}
#: plausible Kinect range after conversion; beyond it the depth scale is wrong
MAX_PLAUSIBLE_MM = 20000


@dataclass(frozen=True)
class RawDataset:
    """Per-dataset defaults (docs/PAPER_NOTES.md, "Depth units" and "Datasets")."""

    name: str
    depth_scale_mm: float  # millimetres per raw depth unit
    camera: Camera
    max_depth_m: float


RAW_DATASETS = {
    "cad60": RawDataset("cad60", 1.0, CAMERAS["cad60"], CAMERAS["cad60"].max_depth_m),
    "cad120": RawDataset("cad120", 0.1, CAMERAS["cad120"], CAMERAS["cad120"].max_depth_m),  # the released code / 10
    "epfl": RawDataset("epfl", 1.0, CAMERAS["epfl"], CAMERAS["epfl"].max_depth_m),
    "released": RawDataset("released", 1.0, CAMERAS["cad60"], MAX_DEPTH_M),  # CAD-60 frames, evaluation range
}


@dataclass(frozen=True)
class RawFrame:
    sequence: str
    number: int
    rgb: Path
    depth: Path
    label: Path | None = None
    split: str | None = None


def _number(path: Path) -> int | None:
    digits = re.findall(r"\d+", path.stem)
    return int(digits[-1]) if digits else None


def _kind(path: Path) -> str | None:
    """'rgb', 'depth' or None from the file name, else its folder name."""
    for text in (path.stem.lower(), path.parent.name.lower()):
        if "depth" in text:
            return "depth"
        if any(token in text for token in ("rgb", "color", "colour")):
            return "rgb"
    return None


def find_paired_frames(raw: Path) -> list[RawFrame]:
    """Pair RGB and depth images under `raw` by (sequence folder, frame number)."""
    found: dict[tuple[str, int], dict[str, Path]] = {}
    for path in sorted(raw.rglob("*")):
        if path.suffix.lower() not in IMAGE_SUFFIXES or not path.is_file():
            continue
        kind, number = _kind(path), _number(path)
        if kind is None or number is None:
            continue
        folder = path.parent
        if folder.name.lower() in ("rgb", "color", "colour", "depth"):
            folder = folder.parent  # rgb/ and depth/ subfolders of one sequence
        sequence = str(folder.relative_to(raw)) if folder != raw else raw.name
        found.setdefault((sequence, number), {})[kind] = path
    frames = [RawFrame(seq, n, files["rgb"], files["depth"]) for (seq, n), files in sorted(found.items())
              if {"rgb", "depth"} <= files.keys()]
    if not frames:
        raise DatasetError(f"{raw}: no RGB/depth pairs found (expected e.g. RGB_1.png + Depth_1.png per sequence "
                           f"folder); is this the raw dataset folder?")
    return frames


def find_released_frames(raw: Path) -> list[RawFrame]:
    frames = []
    for split_dir, split in (("Train", "train"), ("Test", "test")):
        rgb_dir = raw / split_dir / "RGB"
        if not rgb_dir.is_dir():
            raise DatasetError(f"{rgb_dir}: missing; the released layout is {{Train,Test}}/{{RGB,Depth,Semantic_label}}")
        for index, rgb in enumerate(sorted(p for p in rgb_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)):
            depth = raw / split_dir / "Depth" / rgb.name
            label = raw / split_dir / "Semantic_label" / rgb.name
            frames.append(RawFrame(f"{split}-{rgb.stem}", index, rgb, depth, label if label.exists() else None, split))
    return frames


def convert_depth(path: Path, scale_mm: float) -> np.ndarray:
    """Raw depth image -> uint16 millimetres, refusing scales that give implausible values."""
    raw = read_png(path)
    if raw.ndim != 2:
        raise DatasetError(f"{path}: depth must be single-channel, got shape {raw.shape}")
    mm = raw.astype(np.float64) * scale_mm
    valid = mm[mm > 0]
    if valid.size and valid.max() > MAX_PLAUSIBLE_MM:
        raise DatasetError(f"{path}: depth reaches {valid.max() / 1000:.1f} m with --depth-scale {scale_mm} mm/unit; "
                           f"try --depth-scale {scale_mm / 10:g}")
    out = np.clip(np.rint(mm), 0, 65535).astype(np.uint16)
    try:
        check_depth_units(path, out)
    except DatasetError as error:
        raise DatasetError(f"{error} (with --depth-scale {scale_mm} mm/unit; try {scale_mm * 10:g})") from None
    return out


def import_dataset(kind: str, raw: Path, out: Path, *, depth_scale_mm: float | None = None,
                   intrinsics: Intrinsics | None = None, person_label: int = 1, split_by: str = "sequence",
                   seed: int = 0, progress: bool = True) -> int:
    """Convert a raw dataset; returns the number of frames imported (finished ones are skipped)."""
    if kind not in RAW_DATASETS:
        raise ValueError(f"unknown dataset {kind!r}; choose one of: {', '.join(RAW_DATASETS)}")
    raw, out = Path(raw), Path(out)
    if not raw.is_dir():
        raise DatasetError(f"{raw}: not a folder")
    spec = RAW_DATASETS[kind]
    scale = spec.depth_scale_mm if depth_scale_mm is None else depth_scale_mm
    frames = find_released_frames(raw) if kind == "released" else find_paired_frames(raw)
    meta = {"format": FORMAT, "name": out.name, "source": kind, "max_depth_m": spec.max_depth_m,
            "depth_scale_mm": scale}
    write_text(out / "dataset.json", json.dumps(meta, indent=2, sort_keys=True) + "\n")
    imported = 0
    for index, frame in enumerate(tqdm(frames, desc=f"import {kind}", unit="frame",
                                       disable=None if progress else True)):
        name = f"{index:06d}"
        paths = frame_paths(out, name)
        if paths["record"].exists():
            continue
        depth = convert_depth(frame.depth, scale)
        rgb = read_rgb(frame.rgb)
        h, w = depth.shape
        if rgb.shape[:2] != (h, w):  # registered frames at another resolution: bring RGB to the depth grid
            rgb = np.array(Image.fromarray(rgb).resize((w, h), Image.BILINEAR))
        if frame.label is not None:
            labels = read_png(frame.label)
            mask = np.where(labels == person_label, 1, 0).astype(np.uint8)
        else:
            mask = np.full((h, w), IGNORE_LABEL, np.uint8)
        k = intrinsics or spec.camera.intrinsics(w, h)
        extra = {"source": str(frame.rgb.relative_to(raw)), "masks": "label" if frame.label else "none"}
        if frame.split:
            extra["split"] = frame.split
        record = FrameRecord(name, f"{kind}/{frame.sequence}", w, h, k, None, extra)
        write_png(paths["rgb"], rgb)
        write_png(paths["depth"], depth)
        write_png(paths["mask"], mask)
        write_text(paths["record"], record.to_json())
        imported += 1
    records = finalize(out, by=split_by, seed=seed)
    if kind == "released":  # keep the authors' split
        for split in ("train", "test"):
            names = [r.frame for r in records if r.extra.get("split") == split]
            write_text(out / "splits" / f"{split}.txt", "".join(n + "\n" for n in names))
    return imported
