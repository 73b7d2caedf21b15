import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from hdes.data.format import FORMAT, FrameRecord, Intrinsics, PersonRecord, depth_to_png, write_png, write_text
from hdes.data.splits import finalize


REPOSITORY = Path(__file__).parents[1]


def load_script(relative: str):
    """A repository script (e.g. "scripts/tracking_check.py") as a module; its folder goes on sys.path,
    since the scripts of one folder import one another."""
    path = REPOSITORY / relative
    if str(path.parent) not in sys.path:
        sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def write_tiny_dataset(root: Path, frames: int = 4, size=(48, 64), seed: int = 0) -> Path:
    """A hand-made dataset in the hdes format: a box-shaped 'person' at 2 m in front of a 4 m wall."""
    rng = np.random.default_rng(seed)
    h, w = size
    write_text(root / "dataset.json", json.dumps({"format": FORMAT, "name": root.name, "max_depth_m": 10.0}))
    for i in range(frames):
        frame = f"{i:06d}"
        depth = np.full((h, w), 4.0, np.float32)
        mask = np.zeros((h, w), np.uint8)
        x0 = 8 + 4 * i
        mask[10:40, x0:x0 + 12] = 1
        depth[mask == 1] = 2.0
        depth[:2] = 0.0  # a row without measurements
        rgb = (rng.random((h, w, 3)) * 255).astype(np.uint8)
        write_png(root / "rgb" / f"{frame}.png", rgb)
        write_png(root / "depth" / f"{frame}.png", depth_to_png(depth))
        write_png(root / "mask" / f"{frame}.png", mask)
        person = PersonRecord(1, 2.0, (0.0, 0.0, 2.0), int(mask.sum()), (x0, 10, x0 + 12, 40))
        record = FrameRecord(frame, f"seq{i // 2}", w, h, Intrinsics(50.0, 50.0, (w - 1) / 2, (h - 1) / 2), (person,))
        write_text(root / "records" / f"{frame}.json", record.to_json())
    finalize(root)
    return root


@pytest.fixture
def tiny_dataset(tmp_path) -> Path:
    return write_tiny_dataset(tmp_path / "tiny")
