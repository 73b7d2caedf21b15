"""Pre- and post-processing shared by every backend: frames in, predictions at the model's resolution out."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..data.format import PERSON_CLASS


@dataclass(frozen=True)
class Prediction:
    """One frame's result at the model's output resolution (h, w); `to_frame()` brings it to the frame's.

    Post-processing (people, statistics) runs at (h, w); only what is drawn or asked for is upsampled.
    """

    depth_m: np.ndarray  # (h, w) float32 metres, clamped to [0, max_depth_m]
    person_prob: np.ndarray  # (h, w) float32 in [0, 1]
    person_mask: np.ndarray  # (h, w) bool, person_prob > 0.5
    frame_hw: tuple[int, int]  # (H, W) of the frame it came from
    speed_ms: dict[str, float] = field(default_factory=dict)  # stage -> milliseconds (of its batch)

    def to_frame(self) -> Prediction:
        """The prediction bilinearly upsampled to the frame's (H, W) (itself when already there)."""
        h, w = self.frame_hw
        if self.depth_m.shape == (h, w):
            return self
        depth = cv2.resize(self.depth_m, (w, h), interpolation=cv2.INTER_LINEAR)
        prob = cv2.resize(self.person_prob, (w, h), interpolation=cv2.INTER_LINEAR)
        return Prediction(depth, prob, prob > 0.5, (h, w), self.speed_ms)


def as_batch(frames: np.ndarray | list[np.ndarray]) -> np.ndarray:
    """(H, W, 3) RGB, a list of them, or (B, H, W, 3) -> a C-contiguous, writable (B, H, W, 3) uint8 batch.

    uint8 or uint16 (scaled to 8 bits as `hdes run` reads 16-bit images); views such as `bgr[..., ::-1]`
    and read-only arrays (from PIL) are copied.
    """
    if isinstance(frames, (list, tuple)):
        shapes = sorted({np.shape(f) for f in frames})
        if len(shapes) != 1:
            raise ValueError("no frames given" if not shapes else f"frames of different shapes in one batch "
                             f"({', '.join(map(str, shapes))}); predict them one at a time")
        shape, batch = shapes[0], np.stack([np.asarray(f) for f in frames])
    else:
        batch = np.asarray(frames)
        shape = batch.shape
    if batch.ndim == 3:
        batch = batch[None]
    if batch.ndim != 4 or batch.shape[-1] != 3:
        raise ValueError(f"expected RGB frames (H, W, 3) or a batch (B, H, W, 3), got shape {shape}")
    if batch.size == 0:
        raise ValueError(f"empty frame: shape {shape} has no pixels")
    if batch.dtype == np.uint16:
        batch = np.clip(np.rint(batch / 256.0), 0, 255).astype(np.uint8)
    if batch.dtype != np.uint8:
        raise ValueError(f"expected uint8 (or uint16) RGB frames, got {batch.dtype}; for floats in [0, 1] "
                         f"pass (frame * 255).clip(0, 255).astype(np.uint8)")
    if not (batch.flags.c_contiguous and batch.flags.writeable):
        batch = np.array(batch, copy=True)
    return batch


def preprocess(batch: np.ndarray, input_hw: tuple[int, int] | None) -> np.ndarray:
    """(B, H, W, 3) uint8 -> (B, 3, h, w) float32 in [0, 1], resized to input_hw if given: area
    averaging when shrinking (anti-aliased), bilinear when enlarging.

    OpenCV and NumPy, not torch: torch's thread pool would compete with the backend's threads on
    every frame (on a loaded 2-core machine torch took longer than the network here)."""
    if input_hw is not None and tuple(batch.shape[1:3]) != tuple(input_hw):
        h, w = int(input_hw[0]), int(input_hw[1])
        shrink = h <= batch.shape[1] and w <= batch.shape[2]
        batch = np.stack([cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
                          for frame in batch])
    return np.ascontiguousarray(batch.transpose(0, 3, 1, 2), dtype=np.float32) * np.float32(1 / 255)


def average_with_mirror(depth, seg, depth_mirror, seg_mirror):
    """The outputs of a frame and of its mirror image (flipped back to the frame) -> one output:
    depth (B, 1, h, w) m as their geometric mean, seg logits (B, C, h, w) as their mean. NumPy
    arrays or torch tensors; depths are >= 0."""
    return (depth * depth_mirror) ** 0.5, (seg + seg_mirror) / 2


def postprocess(depth: np.ndarray, seg: np.ndarray, frame_hw: tuple[int, int], max_depth_m: float
                ) -> list[Prediction]:
    """Model outputs depth (B, 1, h, w) m and seg logits (B, C, h, w) -> per-frame Predictions at (h, w)."""
    seg = np.asarray(seg, np.float32)
    prob = 1.0 / np.exp(seg - seg[:, PERSON_CLASS:PERSON_CLASS + 1]).sum(axis=1)  # softmax of the person class
    d = np.clip(np.asarray(depth, np.float32)[:, 0], 0.0, max_depth_m)
    frame_hw = (int(frame_hw[0]), int(frame_hw[1]))
    return [Prediction(d[i], prob[i], prob[i] > 0.5, frame_hw) for i in range(len(d))]
