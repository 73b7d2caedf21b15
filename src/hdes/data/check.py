"""`hdes data check`: validate a dataset and summarise it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .format import (DEPTH_SCALE_MM, IGNORE_LABEL, SPLITS, DatasetError, FrameRecord, frame_paths, read_index,
                     read_mask, read_meta, read_png, read_rgb, read_split)

#: a millimetre depth map whose median valid value is below this (mm) is in metres or centimetres
METRES_BELOW_MM = 30
CENTIMETRES_BELOW_MM = 500


@dataclass(frozen=True)
class DatasetReport:
    root: str
    frames: int
    sequences: int
    splits: dict[str, int]
    resolutions: list[str]
    depth_min_m: float
    depth_max_m: float
    valid_share: float  # mean share of pixels with depth
    person_share: float  # mean share of person pixels
    people_mean: float  # people per frame
    people_max: int

    def lines(self) -> list[str]:
        return [
            f"dataset      {self.root}",
            f"frames       {self.frames} in {self.sequences} sequences "
            f"({', '.join(f'{k} {v}' for k, v in self.splits.items())})",
            f"resolution   {', '.join(self.resolutions)}",
            f"depth        {self.depth_min_m:.3f} - {self.depth_max_m:.3f} m, "
            f"{100 * self.valid_share:.1f} % of pixels valid",
            f"people       {self.people_mean:.2f} per frame (max {self.people_max}), "
            f"{100 * self.person_share:.1f} % of pixels",
        ]


#: how far (m) a depth may pass the dataset's declared max_depth_m (rounding, sensor jitter)
MAX_DEPTH_TOLERANCE_M = 0.01
#: frames whose depth units `check_depth_sample` reads when a dataset is opened
DEPTH_SAMPLE_FRAMES = 16


def check_depth_units(path: Path, depth_mm: np.ndarray, max_depth_m: float | None = None,
                      known_units: bool = False) -> None:
    """Raise if a depth PNG looks like metres or centimetres instead of millimetres, or goes beyond
    the dataset's declared max_depth_m (depth in 0.1 mm looks like that).

    Units are judged on the deepest pixel: a frame whose every pixel lies within 3 cm (metres) or
    0.5 m (centimetres) is taken as wrong units, unless the units are known (`hdes data synth`
    writes millimetres, and its randomised cameras may face a person or furniture from 0.3 m)."""
    valid = depth_mm[depth_mm > 0]
    if valid.size == 0:
        return
    deepest_m = float(valid.max()) / DEPTH_SCALE_MM
    if max_depth_m is not None and deepest_m > max_depth_m + MAX_DEPTH_TOLERANCE_M:
        raise DatasetError(f"{path}: depth up to {deepest_m:.3f} m, beyond the dataset's max_depth_m "
                           f"{max_depth_m:g} m (dataset.json); depth PNGs hold millimetres: re-import with "
                           f"--depth-scale (0.1 for tenths of a millimetre)")
    deepest = float(valid.max())
    if known_units:
        return
    if deepest < METRES_BELOW_MM:
        raise DatasetError(f"{path}: depth looks like metres (deepest {deepest:.0f}); store millimetres "
                           f"(x{DEPTH_SCALE_MM:.0f}) or import with --depth-scale")
    if deepest < CENTIMETRES_BELOW_MM:
        raise DatasetError(f"{path}: depth looks like centimetres (deepest {deepest:.0f}); store millimetres "
                           f"(x10) or import with --depth-scale")


def _units_known(meta: dict) -> bool:
    """Datasets that `hdes data synth` wrote hold millimetres by construction."""
    return "synthetic" in meta


def _declared_max_depth_m(meta: dict) -> float | None:
    value = meta.get("max_depth_m")
    return None if value is None else float(value)


def check_depth_sample(root: Path, meta: dict, records: list[FrameRecord]) -> None:
    """The depth-unit checks of `hdes data check` on up to DEPTH_SAMPLE_FRAMES frames spread over
    `records`, the first one included: train and eval refuse wrong units before they start."""
    if not records:
        return
    picks = np.unique(np.linspace(0, len(records) - 1, min(DEPTH_SAMPLE_FRAMES, len(records))).round().astype(int))
    for index in picks:
        path = frame_paths(root, records[index].frame)["depth"]
        depth = read_png(path)
        if depth.dtype != np.uint16:
            raise DatasetError(f"{path}: depth must be a 16-bit PNG in millimetres, got {depth.dtype}")
        check_depth_units(path, depth, _declared_max_depth_m(meta), _units_known(meta))


def check_dataset(root: Path, progress: bool = True) -> DatasetReport:
    """Read every frame; raise DatasetError naming the first broken file."""
    root = Path(root)
    meta = read_meta(root)
    records = read_index(root)
    if not records:
        raise DatasetError(f"{root / 'index.jsonl'}: no frames")
    known = {r.frame for r in records}
    splits = {}
    for split in SPLITS:
        frames = read_split(root, split)
        missing = [f for f in frames if f not in known]
        if missing:
            raise DatasetError(f"{root / 'splits' / f'{split}.txt'}: frame {missing[0]} is not in index.jsonl")
        splits[split] = len(frames)
    depth_min, depth_max = np.inf, 0.0
    valid_shares, person_shares, people = [], [], []
    for record in tqdm(records, desc="checking", unit="frame", disable=None if progress else True):
        paths = frame_paths(root, record.frame)
        rgb = read_rgb(paths["rgb"])
        depth = read_png(paths["depth"])
        mask = read_mask(paths["mask"])
        expected = (record.height, record.width)
        for name, array in (("rgb", rgb), ("depth", depth), ("mask", mask)):
            if array.shape[:2] != expected:
                raise DatasetError(f"{paths[name]}: size {array.shape[1]}x{array.shape[0]}, but the index says "
                                   f"{record.width}x{record.height}")
        if depth.dtype != np.uint16:
            raise DatasetError(f"{paths['depth']}: depth must be a 16-bit PNG in millimetres, got {depth.dtype}")
        check_depth_units(paths["depth"], depth, _declared_max_depth_m(meta), _units_known(meta))
        ids = set(np.unique(mask).tolist()) - {0, IGNORE_LABEL}
        if record.people is not None:
            recorded = {p.id for p in record.people}
            if not recorded <= ids:
                raise DatasetError(f"{paths['mask']}: person {sorted(recorded - ids)[0]} of the index has no pixels")
            people.append(len(recorded))
        else:
            people.append(len(ids))
        valid = depth > 0
        if valid.any():
            depth_min = min(depth_min, float(depth[valid].min()) / DEPTH_SCALE_MM)
            depth_max = max(depth_max, float(depth[valid].max()) / DEPTH_SCALE_MM)
        valid_shares.append(float(valid.mean()))
        person_shares.append(float(((mask > 0) & (mask != IGNORE_LABEL)).mean()))
    return DatasetReport(
        root=str(root), frames=len(records), sequences=len({r.sequence for r in records}), splits=splits,
        resolutions=sorted({f"{r.width}x{r.height}" for r in records}),
        depth_min_m=0.0 if depth_min == np.inf else depth_min, depth_max_m=depth_max,
        valid_share=float(np.mean(valid_shares)), person_share=float(np.mean(person_shares)),
        people_mean=float(np.mean(people)), people_max=int(max(people)),
    )
