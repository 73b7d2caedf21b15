"""`hdes export`: ONNX (opset >= 17, named I/O, metadata), OpenVINO IR, INT8 (static QDQ), TensorRT engines."""

from __future__ import annotations

import sys
import tempfile
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..data.format import DatasetError, atomic_path, check_writable, read_rgb
from .backends import BACKEND_SUFFIXES, _require, load_model, read_onnx_info
from .metadata import ModelInfo, write_onnx_metadata, write_sidecar
from .processing import preprocess

#: export format -> the backend that runs its file (whose suffix is backends.BACKEND_SUFFIXES[backend])
FORMATS = {"onnx": "onnxruntime", "openvino": "openvino", "tensorrt": "tensorrt"}
PRECISIONS = ("fp32", "fp16", "bf16", "int8")
OPSET = 18


def export_onnx(model: nn.Module, info: ModelInfo, out: Path) -> Path:
    """Export `model` with a dynamic batch at info.input_hw (height and width dynamic too when it is None)."""
    model = model.eval().cpu()
    height, width = info.input_hw or (256, 320)
    example = torch.rand(2, 3, height, width)  # batch 2: a batch of 1 would be specialised as a constant
    with torch.no_grad():  # the model's own one-line errors (an input too small), not torch.export's pages
        model(example)
    dims = {0: torch.export.Dim("batch", min=1, max=64)}
    if info.input_hw is None:
        dims.update({2: torch.export.Dim("height", min=32, max=2048), 3: torch.export.Dim("width", min=32, max=2048)})
    dynamic = {"image": dims}
    with atomic_path(out, out.suffix) as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(model, (example,), str(tmp), input_names=["image"], output_names=["depth", "seg"],
                              opset_version=OPSET, dynamo=True, dynamic_shapes=dynamic, external_data=False,
                              verbose=False)
        write_onnx_metadata(tmp, info)
    return out


class _FrameReader:
    """ONNX Runtime calibration data: preprocessed frames from an hdes dataset or a folder of images."""

    def __init__(self, calib: Path, input_hw: tuple[int, int], input_name: str, count: int):
        """Unreadable (e.g. truncated) images are skipped with a warning; none readable is an error."""
        calib = Path(calib)
        if not calib.is_dir():
            raise FileNotFoundError(f"--calib {calib}: not a folder (an hdes dataset or a folder of images)")
        if (calib / "rgb").is_dir():
            paths = sorted((calib / "rgb").glob("*.png"))
        else:
            paths = sorted(p for p in calib.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
        picks = [paths[i] for i in np.linspace(0, len(paths) - 1, min(count, len(paths))).round().astype(int)]
        batches = []
        for path in dict.fromkeys(picks):
            try:
                batches.append({input_name: preprocess(read_rgb(path)[None], input_hw)})
            except DatasetError:
                print(f"hdes export: warning: {path}: unreadable image, not used for calibration", file=sys.stderr)
        if not batches:
            raise FileNotFoundError(f"--calib {calib}: no readable calibration frames (an hdes dataset or a "
                                    f"folder of PNG/JPEG images)")
        self.batches = iter(batches)

    def get_next(self):
        return next(self.batches, None)


def calibration_frames(calib: Path, info: ModelInfo, frames: int) -> _FrameReader:
    """The INT8 calibration frames of --calib for a model of `info`; ValueError or FileNotFoundError naming
    what is wrong (a model of dynamic size, a folder with no readable frames)."""
    if info.input_hw is None:
        raise ValueError("INT8 calibration needs a fixed input size: export with --size HxW")
    return _FrameReader(calib, info.input_hw, "image", frames)


#: how many convolutions, from the image on, stay fp32 in an INT8 export (docs/BENCHMARKS.md, "Parity")
FP32_STEM_CONVS = 2


def stem_convs(onnx_path: Path, count: int = FP32_STEM_CONVS) -> list[str]:
    """The names of the first `count` Conv nodes of an ONNX graph, in graph (topological) order."""
    import onnx

    return [node.name for node in onnx.load(str(onnx_path)).graph.node if node.op_type == "Conv"][:count]


def quantize_int8(onnx_path: Path, out: Path, reader: _FrameReader, fp32_stem_convs: int = FP32_STEM_CONVS) -> Path:
    """Static post-training INT8 (QDQ, MinMax activation ranges, per-channel 7-bit weights) calibrated on
    real frames (`calibration_frames`).

    Weights use 7 of their 8 bits (`reduce_range`): x86 CPUs without VNNI (AVX2 only) sum pairs of
    u8 x s8 products in int16, which saturates with full-range weights; OpenVINO and ONNX Runtime
    both then lose depth on some scenes (docs/BENCHMARKS.md, "Parity").
    The first `fp32_stem_convs` convolutions (the stem, at the highest resolutions) stay fp32: quantising
    them lost up to 0.8 % of the depth pixels of the 240x320 weights (benchmarks/int8_agreement.py).
    """
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    info = read_onnx_info(onnx_path)
    with tempfile.TemporaryDirectory() as work, atomic_path(out, out.suffix) as tmp:
        prepared = Path(work) / "prepared.onnx"
        quant_pre_process(str(onnx_path), str(prepared), skip_symbolic_shape=True)
        quantize_static(str(prepared), str(tmp), reader, quant_format=QuantFormat.QDQ, per_channel=True,
                        reduce_range=True, activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        calibrate_method=CalibrationMethod.MinMax,
                        nodes_to_exclude=stem_convs(prepared, fp32_stem_convs))
        write_onnx_metadata(tmp, replace(info, precision="int8"))
    return out


def export_openvino(onnx_path: Path, out: Path, precision: str) -> Path:
    ov = _require("openvino", "openvino", "openvino")
    info = read_onnx_info(onnx_path)
    model = ov.convert_model(str(onnx_path))
    out.parent.mkdir(parents=True, exist_ok=True)
    ov.save_model(model, str(out), compress_to_fp16=precision == "fp16")
    write_sidecar(out, replace(info, precision=precision))
    return out


def export_tensorrt(onnx_path: Path, out: Path, precision: str, workspace_gb: float = 2.0) -> Path:
    """Build a serialized engine; INT8 uses the QDQ scales already in `onnx_path` (explicit quantization)."""
    trt = _require("tensorrt", "tensorrt", "tensorrt")
    info = read_onnx_info(onnx_path)
    logger = trt.Logger(trt.Logger.WARNING)
    builder = trt.Builder(logger)
    network = builder.create_network(0)
    parser = trt.OnnxParser(network, logger)
    if not parser.parse(Path(onnx_path).read_bytes()):
        raise ValueError(f"{onnx_path}: TensorRT cannot parse it: {parser.get_error(0)}")
    config = builder.create_builder_config()
    config.set_memory_pool_limit(trt.MemoryPoolType.WORKSPACE, int(workspace_gb * (1 << 30)))
    if precision in ("fp16", "int8"):
        config.set_flag(trt.BuilderFlag.FP16)
    if precision == "int8":
        config.set_flag(trt.BuilderFlag.INT8)
    if info.input_hw is None:
        profile = builder.create_optimization_profile()
        profile.set_shape("image", (1, 3, 64, 64), (1, 3, 240, 320), (8, 3, 1080, 1920))
        config.add_optimization_profile(profile)
    engine = builder.build_serialized_network(network, config)
    if engine is None:
        raise ValueError(f"TensorRT failed to build an engine from {onnx_path}")
    with atomic_path(out, out.suffix) as tmp:
        tmp.write_bytes(bytes(engine))
    write_sidecar(out, replace(info, precision=precision))
    return out


def export(model: nn.Module, info: ModelInfo, fmt: str, out: Path, *, precision: str = "fp32",
           calib: Path | None = None, calib_frames: int = 64) -> Path:
    """Export `model` to `fmt` at `precision`; intermediate ONNX files go to a temp folder."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; choose one of: {', '.join(FORMATS)}")
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; choose one of: {', '.join(PRECISIONS)}")
    if precision == "int8" and calib is None:
        raise ValueError("--precision int8 needs --calib DIR (frames of a real dataset to calibrate on)")
    if fmt == "onnx" and precision in ("fp16", "bf16"):
        raise ValueError(f"ONNX export is fp32 or int8; {precision} is a runtime choice: use --format openvino "
                         f"or tensorrt")
    if fmt == "tensorrt" and precision == "bf16":
        raise ValueError("TensorRT engines here are fp32, fp16 or int8")
    out = Path(out)
    suffix = BACKEND_SUFFIXES[FORMATS[fmt]]
    if out.suffix.lower() != suffix:
        raise ValueError(f"--out {out}: {fmt} exports are {suffix} files (hdes opens a model by its suffix); "
                         f"name it {out.with_suffix(suffix).name}")
    check_writable(out, "--out")
    # read before the export, so that a bad --calib fails at once
    reader = calibration_frames(calib, info, calib_frames) if precision == "int8" else None
    with tempfile.TemporaryDirectory() as tmp:
        onnx_path = export_onnx(model, info, out if fmt == "onnx" and precision == "fp32" else Path(tmp) / "m.onnx")
        if reader is not None:
            onnx_path = quantize_int8(onnx_path, out if fmt == "onnx" else Path(tmp) / "m.int8.onnx", reader)
        if fmt == "openvino":
            return export_openvino(onnx_path, out, precision)
        if fmt == "tensorrt":
            return export_tensorrt(onnx_path, out, precision)
    return out


def export_checkpoint(ckpt: Path, fmt: str, out: Path, *, precision: str = "fp32",
                      input_hw: tuple[int, int] | None = None, dynamic: bool = False, calib: Path | None = None,
                      calib_frames: int = 64) -> Path:
    """Export a checkpoint (or .safetensors weights) at `input_hw`, else at the run's training size."""
    if dynamic and input_hw:
        raise ValueError("give --size HxW or --dynamic, not both")
    model, info = load_model(ckpt)
    size = None if dynamic else (input_hw or info.input_hw)
    if size is None and not dynamic:
        raise ValueError(f"{ckpt} was trained at native size: give --size HxW (e.g. 240x320) or --dynamic")
    info = replace(info, input_hw=size, precision=precision)
    return export(model, info, fmt, out, precision=precision, calib=calib, calib_frames=calib_frames)
