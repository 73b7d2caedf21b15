"""The hdes RGB-D person dataset format (docs/DATASETS.md) and its atomic file I/O.

    DIR/dataset.json          {"format": "hdes-rgbd/1", "name", "preset", "max_depth_m", ...}
    DIR/rgb/<frame>.png       8-bit RGB
    DIR/depth/<frame>.png     16-bit, millimetres, 0 = no measurement
    DIR/mask/<frame>.png      8-bit: 0 background, k = person instance k, 255 = ignore
    DIR/records/<frame>.json  one frame's record, written last (a frame is complete iff it exists)
    DIR/index.jsonl           all records, one per line, sorted by frame id
    DIR/splits/{train,test}.txt  frame ids
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

FORMAT = "hdes-rgbd/1"
IGNORE_LABEL = 255
PERSON_CLASS = 1  # semantic label of person pixels (0 is background)
DEPTH_SCALE_MM = 1000.0
MAX_DEPTH_M = 10.0  # depth range of the models' output and of evaluation (docs/PAPER_NOTES.md)
SPLITS = ("train", "test")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera in pixels: focal lengths fx, fy > 0, principal point cx, cy; all finite."""

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in self.as_tuple()) or self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"intrinsics fx={self.fx:g} fy={self.fy:g} cx={self.cx:g} cy={self.cy:g} are not a "
                             f"camera: fx and fy must be positive pixels and all four finite")

    def scaled(self, sx: float, sy: float) -> Intrinsics:
        """Intrinsics after resizing the image by (sx, sy) (pixel-centre convention)."""
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return self.fx, self.fy, self.cx, self.cy


@dataclass(frozen=True)
class PersonRecord:
    """Ground truth of one visible person. distance_m: median depth of its pixels."""

    id: int
    distance_m: float
    centroid_m: tuple[float, float, float]
    pixels: int
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), pixels


@dataclass(frozen=True)
class FrameRecord:
    frame: str
    sequence: str
    width: int
    height: int
    intrinsics: Intrinsics
    people: tuple[PersonRecord, ...] | None = None  # None: per-person ground truth unknown
    extra: dict = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @staticmethod
    def from_dict(data: dict) -> FrameRecord:
        people = data.get("people")
        return FrameRecord(
            frame=str(data["frame"]), sequence=str(data["sequence"]), width=int(data["width"]),
            height=int(data["height"]), intrinsics=Intrinsics(**data["intrinsics"]),
            people=None if people is None else tuple(
                PersonRecord(p["id"], p["distance_m"], tuple(p["centroid_m"]), p["pixels"], tuple(p["bbox"]))
                for p in people),
            extra=data.get("extra", {}),
        )


class DatasetError(ValueError):
    """A dataset file is missing or wrong; the message names the file and the fix."""


# -- atomic writes -------------------------------------------------------------------------

@contextmanager
def atomic_path(path: Path, suffix: str = ".tmp") -> Iterator[Path]:
    """The one atomic write: a temp file beside `path` to write to. When the block ends without an
    error the temp file gets the usual permissions (mkstemp makes it 0600) and replaces `path`;
    on any error it is removed. `path` is always absent, the old file or the complete new file.

        with atomic_path(out, ".onnx") as tmp:
            write_to(tmp)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_writable(path: Path, option: str, *, folder_wanted: bool = False) -> None:
    """OSError naming `option` and `path` unless a file (or, folder_wanted, a folder) can be created at
    (or in) `path`: tried in the nearest existing folder with a temp file removed at once, so a refused
    run leaves nothing."""
    target = Path(path).absolute()
    folder = target
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        if folder == target and folder_wanted:
            raise NotADirectoryError(f"{option} {path}: is a file; give a folder (created if missing)")
        if folder != target:
            raise NotADirectoryError(f"{option} {path}: {folder} is a file, not a folder; choose another path")
        folder = folder.parent
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".hdes-probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise OSError(f"{option} {path}: cannot write there ({error.strerror or error}); "
                      "choose a folder you can write to") from None


def remove_stale_temp_files(path: Path, suffix: str = ".tmp") -> None:
    """Delete the temp files `atomic_path(path)` leaves when its process is killed (kill -9)."""
    path = Path(path)
    for stale in path.parent.glob(f".{path.name}.*{suffix}"):
        stale.unlink(missing_ok=True)


def write_text(path: Path, text: str) -> None:
    """Write text so that `path` is either absent, the old file, or the complete new file."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_png(path: Path, array: np.ndarray) -> None:
    """Atomically write uint8 (H, W) / (H, W, 3) or uint16 (H, W) as PNG (fast zlib level 1)."""
    with atomic_path(path) as tmp:
        Image.fromarray(array).save(tmp, format="PNG", compress_level=1)


def write_image(path: Path, rgb: np.ndarray) -> None:
    """Atomically write an (H, W, 3) uint8 picture: JPEG (quality 85) when `path` ends in .jpg or
    .jpeg, else PNG."""
    path = Path(path)
    if path.suffix.lower() not in (".jpg", ".jpeg"):
        return write_png(path, rgb)
    with atomic_path(path, path.suffix) as tmp:
        Image.fromarray(rgb).save(tmp, format="JPEG", quality=85)


# -- reading ---------------------------------------------------------------------------------

def read_png(path: Path) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: missing file")
    try:
        with Image.open(path) as image:
            image.load()
            return np.array(image)
    except (OSError, SyntaxError) as error:
        raise DatasetError(f"{path}: unreadable image ({error}); regenerate or re-import this frame") from None


def read_rgb(path: Path) -> np.ndarray:
    """(H, W, 3) uint8."""
    image = read_png(path)
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise DatasetError(f"{path}: expected an RGB image, got shape {image.shape}")
    return np.ascontiguousarray(image[..., :3])


def read_depth_m(path: Path) -> np.ndarray:
    """(H, W) float32 metres from a 16-bit millimetre PNG; 0 = no measurement."""
    depth = read_png(path)
    if depth.dtype != np.uint16 and depth.dtype != np.int32:
        raise DatasetError(f"{path}: depth must be a 16-bit PNG in millimetres, got {depth.dtype}")
    if depth.ndim != 2:
        raise DatasetError(f"{path}: depth must be single-channel, got shape {depth.shape}")
    return depth.astype(np.float32) / DEPTH_SCALE_MM


def depth_to_png(depth_m: np.ndarray) -> np.ndarray:
    """Metres (0 = invalid) -> uint16 millimetres, rounded; NaN and negatives become 0."""
    depth_m = np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(np.rint(depth_m * DEPTH_SCALE_MM), 0, 65535).astype(np.uint16)


def read_mask(path: Path) -> np.ndarray:
    """(H, W) uint8 instance mask."""
    mask = read_png(path)
    if mask.ndim != 2 or mask.dtype != np.uint8:
        raise DatasetError(f"{path}: mask must be a single-channel 8-bit PNG, got {mask.dtype} {mask.shape}")
    return mask


def frame_paths(root: Path, frame: str) -> dict[str, Path]:
    root = Path(root)
    return {"rgb": root / "rgb" / f"{frame}.png", "depth": root / "depth" / f"{frame}.png",
            "mask": root / "mask" / f"{frame}.png", "record": root / "records" / f"{frame}.json"}


def read_meta(root: Path) -> dict:
    path = Path(root) / "dataset.json"
    if not path.is_file():
        raise DatasetError(f"{path}: missing; is {root} an hdes dataset? Create one with `hdes data synth` "
                           f"or `hdes data import`")
    try:
        meta = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise DatasetError(f"{path}: not valid JSON ({error}); restore it or rerun the command that made "
                           f"the dataset") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise DatasetError(f"{path}: format {found!r}, expected {FORMAT!r}")
    return meta


def read_index(root: Path) -> list[FrameRecord]:
    path = Path(root) / "index.jsonl"
    if not path.is_file():
        raise DatasetError(f"{path}: missing; the dataset is unfinished: rerun the `hdes data synth` or "
                           f"`hdes data import` command that made it (finished frames are kept)")
    records = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if line.strip():
            try:
                records.append(FrameRecord.from_dict(json.loads(line)))
            except (KeyError, TypeError, ValueError) as error:
                raise DatasetError(f"{path}:{number}: bad record ({error})") from None
    return records


def read_split(root: Path, split: str) -> list[str]:
    path = Path(root) / "splits" / f"{split}.txt"
    if not path.is_file():
        raise DatasetError(f"{path}: missing split; choose one of {', '.join(SPLITS)} or rebuild the index")
    return [line.strip() for line in path.read_text().splitlines() if line.strip()]


def completed_records(root: Path) -> list[FrameRecord]:
    """Records of the frames whose files are all written (records/ holds one JSON per frame)."""
    directory = Path(root) / "records"
    if not directory.is_dir():
        return []
    return [FrameRecord.from_dict(json.loads(p.read_text())) for p in sorted(directory.glob("*.json"))]


def write_index(root: Path, records: list[FrameRecord]) -> None:
    records = sorted(records, key=lambda r: r.frame)
    write_text(Path(root) / "index.jsonl", "".join(r.to_json() + "\n" for r in records))
