"""Inference backends behind one interface: `run(x (B, 3, h, w) float32) -> (depth, seg)` numpy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..data.format import MAX_DEPTH_M
from .metadata import ONNX_METADATA_KEY, ModelInfo, read_sidecar

BACKENDS = ("torch", "onnxruntime", "openvino", "tensorrt")
#: the file each exported backend runs; anything else (.pt, .safetensors, a run folder) is a torch checkpoint
BACKEND_SUFFIXES = {"onnxruntime": ".onnx", "openvino": ".xml", "tensorrt": ".engine"}


class BackendUnavailable(ImportError):
    """The backend's package is not installed; the message says what to install."""


def _require(module: str, package: str, backend: str):
    try:
        return __import__(module)
    except ImportError:
        raise BackendUnavailable(f"backend {backend!r} needs the {package} package: pip install {package}") from None


def model_info(model: nn.Module, name: str, options: dict, input_hw: tuple[int, int] | None,
               max_depth_m: float = MAX_DEPTH_M, precision: str = "fp32",
               canonical_focal_ratio: float | None = None, trained_width_px: int | None = None,
               fusion: dict | None = None) -> ModelInfo:
    return ModelInfo(name, dict(options), input_hw, model.num_classes, model.output_stride, max_depth_m, precision,
                     canonical_focal_ratio=canonical_focal_ratio, trained_width_px=trained_width_px, fusion=fusion)


def load_model(path: Path) -> tuple[nn.Module, ModelInfo]:
    """A checkpoint's (or weights file's) model, weights loaded, and its ModelInfo at the training size
    (input_hw None when it trained at native size)."""
    from ..engine.checkpoint import model_from_checkpoint
    from ..engine.config import TrainConfig

    model, checkpoint = model_from_checkpoint(Path(path))
    config = TrainConfig.from_dict(checkpoint["config"])
    return model, model_info(model, config.model, config.model_options, config.resize, config.max_depth_m,
                             canonical_focal_ratio=config.canonical_focal_ratio,
                             trained_width_px=config.resize[1] if config.resize else None,
                             fusion=checkpoint.get("fusion"))


class TorchBackend:
    """A model in PyTorch (eager), from a module or an hdes checkpoint."""

    name = "torch"

    def __init__(self, model: nn.Module | str | Path, device: str = "cpu", info: ModelInfo | None = None,
                 threads: int | None = None):
        from ..engine.distributed import resolve_device

        self.device = resolve_device(device)
        if threads:
            torch.set_num_threads(threads)
        if not isinstance(model, nn.Module):
            model, saved = load_model(Path(model))
            info = info or saved
        self.model = model.eval().to(self.device, memory_format=torch.channels_last)
        self.info = info or model_info(model, type(model).__name__.lower(), {}, None)

    @torch.inference_mode()
    def run(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        image = torch.from_numpy(x).to(self.device).contiguous(memory_format=torch.channels_last)
        out = self.model(image)
        return out["depth"].float().cpu().numpy(), out["seg"].float().cpu().numpy()


def read_onnx_info(path: Path) -> ModelInfo:
    onnx = _require("onnx", "onnx", "onnxruntime")
    model = onnx.load(str(path), load_external_data=False)
    for prop in model.metadata_props:
        if prop.key == ONNX_METADATA_KEY:
            return ModelInfo.from_json(prop.value)
    raise ValueError(f"{path}: no hdes metadata; export it with `hdes export`")


class OnnxRuntimeBackend:
    """ONNX Runtime on the CPU (or CUDA with device='cuda'), all graph optimisations on."""

    name = "onnxruntime"

    def __init__(self, path: str | Path, device: str = "cpu", threads: int | None = None, spinning: bool = True):
        ort = _require("onnxruntime", "onnxruntime", self.name)
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such ONNX file")
        self.info = read_onnx_info(path)
        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        if threads:
            options.intra_op_num_threads = threads
            options.inter_op_num_threads = 1
        if not spinning:  # sessions that alternate call by call otherwise slow each other down
            options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        providers = ["CUDAExecutionProvider", "CPUExecutionProvider"] if device.startswith("cuda") else \
            ["CPUExecutionProvider"]
        self.session = ort.InferenceSession(str(path), options, providers=providers)
        self.input_name = self.session.get_inputs()[0].name

    def run(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        depth, seg = self.session.run(["depth", "seg"], {self.input_name: x})
        return depth, seg


class OpenVINOBackend:
    """OpenVINO on the CPU: an IR (.xml + .hdes.json) or an exported ONNX file."""

    name = "openvino"

    def __init__(self, path: str | Path, device: str = "cpu", threads: int | None = None,
                 precision: str | None = None):
        ov = _require("openvino", "openvino", self.name)
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such model file")
        self.info = read_onnx_info(path) if path.suffix == ".onnx" else read_sidecar(path)
        precision = precision or self.info.precision
        config = {"PERFORMANCE_HINT": "LATENCY"}
        if threads:
            config["INFERENCE_NUM_THREADS"] = threads
        if precision in ("fp32", "int8"):
            config["INFERENCE_PRECISION_HINT"] = "f32"
        elif precision == "bf16":
            config["INFERENCE_PRECISION_HINT"] = "bf16"
        core = ov.Core()
        self.compiled = core.compile_model(core.read_model(str(path)), "GPU" if device.startswith("gpu") else "CPU",
                                           config)
        self.request = self.compiled.create_infer_request()

    def run(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        result = self.request.infer({0: x})
        return result[self.compiled.output("depth")], result[self.compiled.output("seg")]


class TensorRTBackend:
    """A serialized TensorRT engine (.engine + .hdes.json) on a CUDA GPU, I/O through torch tensors."""

    name = "tensorrt"

    def __init__(self, path: str | Path, device: str = "cuda", threads: int | None = None):
        trt = _require("tensorrt", "tensorrt", self.name)
        if not torch.cuda.is_available():
            raise BackendUnavailable("backend 'tensorrt' needs a CUDA GPU; none is visible here")
        path = Path(path)
        self.info = read_sidecar(path)
        self.device = torch.device(device if device.startswith("cuda") else "cuda")
        self.runtime = trt.Runtime(trt.Logger(trt.Logger.WARNING))
        self.engine = self.runtime.deserialize_cuda_engine(path.read_bytes())
        if self.engine is None:
            raise ValueError(f"{path}: TensorRT could not deserialize this engine (built by another version or GPU?)")
        self.context = self.engine.create_execution_context()
        self.stream = torch.cuda.Stream(self.device)

    def run(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        image = torch.from_numpy(x).to(self.device)
        self.context.set_input_shape("image", tuple(image.shape))
        outputs = {}
        for name in ("depth", "seg"):
            shape = tuple(self.context.get_tensor_shape(name))
            outputs[name] = torch.empty(shape, dtype=torch.float32, device=self.device)
            self.context.set_tensor_address(name, outputs[name].data_ptr())
        self.context.set_tensor_address("image", image.data_ptr())
        self.context.execute_async_v3(self.stream.cuda_stream)
        self.stream.synchronize()
        return outputs["depth"].cpu().numpy(), outputs["seg"].cpu().numpy()


def backend_for(path_or_model) -> str:
    """The backend that runs a model file, from its suffix (.onnx, .xml, .engine; else torch)."""
    if isinstance(path_or_model, nn.Module):
        return "torch"
    suffix = Path(path_or_model).suffix.lower()
    return next((name for name, s in BACKEND_SUFFIXES.items() if s == suffix), "torch")


def open_backend(path_or_model, backend: str | None = None, device: str = "cpu", threads: int | None = None):
    """The backend object for a model file (or module, for torch); backend None: from the file's suffix."""
    backend = backend or backend_for(path_or_model)
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of: {', '.join(BACKENDS)}")
    cls = {"torch": TorchBackend, "onnxruntime": OnnxRuntimeBackend, "openvino": OpenVINOBackend,
           "tensorrt": TensorRTBackend}[backend]
    return cls(path_or_model, device=device, threads=threads)
