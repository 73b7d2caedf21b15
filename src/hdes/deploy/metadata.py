"""What a deployed model needs to be used correctly, stored with it."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .. import __version__
from ..data.format import MAX_DEPTH_M

NORMALISATION = "rgb / 255, no mean/std (as the authors' code)"


@dataclass(frozen=True)
class ModelInfo:
    model: str
    options: dict
    input_hw: tuple[int, int] | None  # None: dynamic height and width
    num_classes: int
    output_stride: int
    max_depth_m: float = MAX_DEPTH_M
    precision: str = "fp32"
    normalisation: str = NORMALISATION
    hdes_version: str = __version__
    extra: dict = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @staticmethod
    def from_json(text: str) -> ModelInfo:
        data = json.loads(text)
        data["input_hw"] = tuple(data["input_hw"]) if data.get("input_hw") else None
        return ModelInfo(**data)


def sidecar(path: Path) -> Path:
    """Where IR and engine files keep their ModelInfo: <file>.hdes.json."""
    return Path(str(path) + ".hdes.json")


def write_sidecar(path: Path, info: ModelInfo) -> None:
    from ..data.format import write_text

    write_text(sidecar(path), info.to_json() + "\n")


def read_sidecar(path: Path) -> ModelInfo:
    meta = sidecar(path)
    if not meta.is_file():
        raise FileNotFoundError(f"{meta}: missing; it is written by `hdes export` beside {Path(path).name}")
    return ModelInfo.from_json(meta.read_text())
