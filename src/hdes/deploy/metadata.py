"""What a deployed model needs to be used correctly, stored with it."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .. import __version__
from ..data.format import MAX_DEPTH_M

NORMALISATION = "rgb / 255, no mean/std (as the authors' code)"
ONNX_METADATA_KEY = "hdes"  # the ONNX metadata property holding ModelInfo as JSON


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
    #: fx / width of the camera whose depth the network predicts (None: metric depth for any camera)
    canonical_focal_ratio: float | None = None
    #: input width (px) the network was trained at: its canonical ratio holds at that width (None: unknown)
    trained_width_px: int | None = None
    #: how far each distance source is off with these weights (hdes.perception.geometry.FusionCalibration
    #: as a dict; None: not calibrated, the default calibration applies)
    fusion: dict | None = None

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @staticmethod
    def from_json(text: str) -> ModelInfo:
        data = json.loads(text)
        data["input_hw"] = tuple(data["input_hw"]) if data.get("input_hw") else None
        return ModelInfo(**data)


def write_onnx_metadata(path: Path, info: ModelInfo) -> None:
    """Replace an ONNX file's metadata by `info` (the JSON under ONNX_METADATA_KEY, plus readable copies
    of the main fields for tools such as Netron) and its doc string."""
    import onnx

    proto = onnx.load(str(path))
    del proto.metadata_props[:]
    for key, value in {ONNX_METADATA_KEY: info.to_json(), "model": info.model, "precision": info.precision,
                       "input_size": "dynamic" if info.input_hw is None else "x".join(map(str, info.input_hw)),
                       "normalisation": info.normalisation, "max_depth_m": str(info.max_depth_m)}.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    proto.doc_string = f"hdes {info.model}: image (B,3,H,W) RGB/255 -> depth (B,1,h,w) m, seg (B,C,h,w) logits"
    onnx.save(proto, str(path))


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
