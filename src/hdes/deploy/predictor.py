"""`hdes.Predictor`: one API over every backend, frames in, depth and person masks out."""

from __future__ import annotations

import copy
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..canonical_camera import camera_focal_ratio, depth_scale, input_focal_ratio
from ..data.format import Intrinsics
from .backends import open_backend
from .processing import Prediction, as_batch, average_with_mirror, postprocess, preprocess


class Predictor:
    """Run a model on RGB frames with any backend.

        predictor = Predictor("runs/x/best.pt")                       # PyTorch
        predictor = Predictor("hdesnet.onnx")                         # ONNX Runtime (.xml: OpenVINO, .engine: TensorRT)
        result = predictor.predict(rgb)                               # (H, W, 3) uint8
        result.depth_m, result.person_prob, result.person_mask        # (h, w) each, the model's resolution
        predictor.predict(rgb, full_resolution=True)                  # (H, W) each, the frame's
        Predictor(flip_average=True)                                  # the mirror image too: 2x the network

    Frames are resized to the model's input size (when it has one), the same way for every backend.
    People with distances and track ids: `hdes.perception.Perception(predictor)`.
    """

    def __init__(self, path_or_model=None, backend: str | None = None, device: str = "cpu",
                 threads: int | None = None, input_hw: tuple[int, int] | None = None, flip_average: bool = False):
        """path_or_model: a model file or module, or the name of shipped weights (SHIPPED_WEIGHTS;
        default: the default's); backend: torch,
        onnxruntime, openvino or tensorrt (default: from the file's suffix, as `backends.backend_for`);
        input_hw overrides the model's input size (torch and dynamic exports accept any size);
        flip_average also runs the network on each frame's mirror image and averages the two
        (`average_with_mirror`): twice the network's time, a little more accuracy (docs/BENCHMARKS.md)."""
        source = model_source(path_or_model)
        self.model_path = Path(source) if isinstance(source, (str, Path)) else None  # None: a module
        self.backend = open_backend(source, backend, device, threads)
        self.info = replace(self.backend.info, input_hw=input_hw) if input_hw else self.backend.info
        self.flip_average = flip_average

    @property
    def input_hw(self) -> tuple[int, int] | None:
        return self.info.input_hw

    def at_trained_size(self) -> Predictor:
        """This predictor at the model's own input size, sharing its backend (itself when already)."""
        if self.info.input_hw == self.backend.info.input_hw:
            return self
        twin = copy.copy(self)
        twin.info = self.backend.info
        return twin

    def predict(self, frames: np.ndarray | list[np.ndarray], *, intrinsics: Intrinsics | None = None,
                full_resolution: bool = False) -> Prediction | list[Prediction]:
        """One (H, W, 3) uint8 frame -> Prediction; a list or (B, H, W, 3) batch -> list of Predictions.

        Predictions are at the model's output resolution (fast); `full_resolution=True` upsamples them
        to each frame's (H, W). intrinsics: the frames' camera (pixels of the frame).
        """
        single = isinstance(frames, np.ndarray) and frames.ndim == 3
        batch = as_batch(frames)
        start = time.perf_counter()
        x = preprocess(batch, self.input_hw)
        preprocessed = time.perf_counter()
        depth, seg = self.backend.run(x)
        if self.flip_average:  # copies first: a backend may reuse its output buffers on the next run
            depth, seg = np.array(depth), np.array(seg)
            depth_mirror, seg_mirror = self.backend.run(np.ascontiguousarray(x[..., ::-1]))
            depth, seg = average_with_mirror(depth, seg, depth_mirror[..., ::-1], seg_mirror[..., ::-1])
        scale = self._depth_scale(batch.shape[2], intrinsics)
        if scale != 1.0:
            depth = depth * scale
        ran = time.perf_counter()
        results = postprocess(depth, seg, batch.shape[1:3], self.info.max_depth_m)
        if full_resolution:
            results = [result.to_frame() for result in results]
        speed = {"preprocess": 1000 * (preprocessed - start), "network": 1000 * (ran - preprocessed),
                 "postprocess": 1000 * (time.perf_counter() - ran)}
        results = [replace(result, speed_ms=speed) for result in results]
        return results[0] if single else results

    def _depth_scale(self, frame_width: int, intrinsics: Intrinsics | None) -> float:
        """Metres per unit of network depth (canonical-camera models), at the input width in use; the
        default camera when the frames' intrinsics are not given."""
        fx = intrinsics.fx if intrinsics is not None else camera_focal_ratio() * frame_width
        input_width = self.input_hw[1] if self.input_hw else frame_width
        ratio = input_focal_ratio(self.info.canonical_focal_ratio, self.info.trained_width_px, input_width)
        return depth_scale(fx, frame_width, ratio)


#: the HDES-Net weights shipped inside the package, by the names `Predictor` and `hdes run --model` take
#: (docs/MODEL_CARD.md); the release tests run each of them
SHIPPED_WEIGHTS = {"hdesnet-120x160": "hdesnet_cad60.safetensors",
                   "hdesnet-240x320": "hdesnet_cad60_240x320.safetensors"}
DEFAULT_WEIGHTS = "hdesnet-120x160"


def shipped_weights_path(name: str = DEFAULT_WEIGHTS) -> Path:
    """The file of the shipped weights called `name` (a key of SHIPPED_WEIGHTS)."""
    return Path(__file__).resolve().parent.parent / "weights" / SHIPPED_WEIGHTS[name]


def default_model_path() -> Path:
    """The default weights shipped inside the package."""
    return shipped_weights_path()


def model_source(path_or_model):
    """What `Predictor` opens: the default weights for None, a shipped file for a SHIPPED_WEIGHTS name,
    anything else (a path, a module) as it is."""
    if path_or_model is None:
        return default_model_path()
    if isinstance(path_or_model, str) and path_or_model in SHIPPED_WEIGHTS:
        return shipped_weights_path(path_or_model)
    if isinstance(path_or_model, (str, Path)) and not Path(path_or_model).exists():
        raise ValueError(f"{path_or_model}: no such model file; give a checkpoint, .safetensors, .onnx, .xml or "
                         f".engine file, or shipped weights: {', '.join(SHIPPED_WEIGHTS)}")
    return path_or_model
