"""`hdes.Predictor`: one API over every backend, frames in, frame-sized depth and person masks out."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .backends import open_backend
from .processing import Prediction, as_batch, postprocess, preprocess


class Predictor:
    """Run a model on RGB frames with any backend.

        predictor = Predictor("runs/x/best.pt")                       # PyTorch
        predictor = Predictor("hdesnet.onnx", backend="onnxruntime")  # or "openvino", "tensorrt"
        result = predictor.predict(rgb)                               # (H, W, 3) uint8
        result.depth_m, result.person_prob, result.person_mask        # (H, W) each

    Frames are resized to the model's input size (when it has one) and the outputs brought
    back to each frame's size, the same way for every backend.
    """

    def __init__(self, path_or_model=None, backend: str = "torch", device: str = "cpu", threads: int | None = None,
                 input_hw: tuple[int, int] | None = None):
        """path_or_model: a model file or module (default: the shipped weights); input_hw overrides the
        model's input size (torch and dynamic exports accept any size)."""
        self.backend = open_backend(default_model_path() if path_or_model is None else path_or_model, backend,
                                    device, threads)
        self.info = replace(self.backend.info, input_hw=input_hw) if input_hw else self.backend.info

    @property
    def input_hw(self) -> tuple[int, int] | None:
        return self.info.input_hw

    def predict(self, frames: np.ndarray | list[np.ndarray]) -> Prediction | list[Prediction]:
        """One (H, W, 3) uint8 frame -> Prediction; a list or (B, H, W, 3) batch -> list of Predictions."""
        single = isinstance(frames, np.ndarray) and frames.ndim == 3
        batch = as_batch(frames)
        depth, seg = self.backend.run(preprocess(batch, self.input_hw))
        results = postprocess(depth, seg, batch.shape[1:3], self.info.max_depth_m)
        return results[0] if single else results

    def people(self, frame: np.ndarray, *, intrinsics: tuple[float, float, float, float] | None = None,
               hfov_deg: float | None = None, warn_distance_m: float | None = None):
        """The people in one (H, W, 3) uint8 frame, nearest first (`hdes.perception.people.Person`)."""
        from ..perception.people import find_people, intrinsics_for

        prediction = self.predict(frame)
        camera = intrinsics_for(frame.shape[1], frame.shape[0], intrinsics=intrinsics, hfov_deg=hfov_deg)
        people, _ = find_people(prediction.depth_m, prediction.person_mask, camera, warn_distance_m=warn_distance_m)
        return people


def default_model_path() -> Path:
    """The weights shipped inside the package."""
    return Path(__file__).resolve().parent.parent / "weights" / "hdesnet_cad60.safetensors"
