"""Training-time transforms on a sample dict; geometry keeps depth metric and intrinsics right.

A sample holds image (3, H, W) float [0, 1], depth (1, H, W) metres, labels (H, W) and
instance (H, W) long, intrinsics (4,) = fx, fy, cx, cy in pixels. `Transform` adds depth_scale
(): metres per unit of network depth (1 without a canonical camera, see `hdes.canonical_camera`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from ..canonical_camera import depth_scale
from ..resample import resize_labels
from .format import IGNORE_LABEL, PERSON_CLASS


@dataclass(frozen=True)
class TransformConfig:
    """The paper's augmentation is `hflip` alone, at the native size (no resize)."""

    hflip: bool = True
    resize: tuple[int, int] | None = None  # (H, W) applied first
    crop: tuple[int, int] | None = None  # random (H, W) crop after resizing
    color_jitter: float = 0.0  # max relative change of brightness, contrast and saturation
    zoom_out: float = 0.0  # share of samples shrunk into a mirrored canvas of the same size (small people)
    zoom_out_min_scale: float = 0.3  # smallest shrink factor of zoom_out (uniform in [min, 1))
    # share of samples cropped around a person and enlarged to the training size, before resizing (near
    # people, cut by the border; sharp where the frames are larger than the training size)
    zoom_in: float = 0.0
    zoom_in_min_ratio: float = 0.5  # smallest side of the zoom_in crop over the frame's (uniform in [min, 1))
    canonical_focal_ratio: float | None = None  # fx / width of the canonical camera (None: metric depth)


def hflip(sample: dict) -> dict:
    out = dict(sample)
    for key in ("image", "depth", "labels", "instance"):
        out[key] = sample[key].flip(-1)
    fx, fy, cx, cy = sample["intrinsics"].tolist()
    width = sample["image"].shape[-1]
    out["intrinsics"] = torch.tensor([fx, fy, width - 1 - cx, cy], dtype=torch.float32)
    return out


def resize(sample: dict, size: tuple[int, int]) -> dict:
    """Bilinear image; nearest depth (metric values untouched, holes stay holes) and masks."""
    height, width = sample["image"].shape[-2:]
    out = dict(sample)
    out["image"] = F.interpolate(sample["image"][None], size=size, mode="bilinear", align_corners=False,
                                 antialias=True)[0].clamp(0, 1)
    out["depth"] = F.interpolate(sample["depth"][None], size=size, mode="nearest")[0]
    out["labels"] = resize_labels(sample["labels"][None], size)[0]
    out["instance"] = resize_labels(sample["instance"][None], size)[0]
    sx, sy = size[1] / width, size[0] / height
    fx, fy, cx, cy = sample["intrinsics"].tolist()
    out["intrinsics"] = torch.tensor([fx * sx, fy * sy, (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5])
    return out


def crop(sample: dict, top: int, left: int, size: tuple[int, int]) -> dict:
    h, w = size
    out = dict(sample)
    for key in ("image", "depth", "labels", "instance"):
        out[key] = sample[key][..., top:top + h, left:left + w]
    fx, fy, cx, cy = sample["intrinsics"].tolist()
    out["intrinsics"] = torch.tensor([fx, fy, cx - left, cy - top])
    return out


def zoom_out(sample: dict, scale: float, top: int, left: int) -> dict:
    """Shrink the sample by `scale` and place it at (top, left) in a canvas of its own size, as
    if a camera of focal length fx * scale saw a larger world. Left and right, the canvas holds
    mirror images of the frame (a mirrored person is still a person); above and below, its
    edge rows stretched (mirroring there would show people upside down), labelled background,
    or unknown where the edge is a person. Depth in the canvas is unknown (0, out of the depth
    loss), instances 0.
    """
    height, width = sample["image"].shape[-2:]
    small_hw = (max(1, round(height * scale)), max(1, round(width * scale)))
    small = resize(sample, small_hw)
    rows, columns = (top, height - small_hw[0] - top), (left, width - small_hw[1] - left)
    image = np.pad(small["image"].numpy(), ((0, 0), (0, 0), columns), mode="symmetric")
    image = np.pad(image, ((0, 0), rows, (0, 0)), mode="edge")
    labels = np.pad(small["labels"].numpy(), ((0, 0), columns), mode="symmetric")
    edges = np.where(labels[[0, -1]] == PERSON_CLASS, IGNORE_LABEL, labels[[0, -1]])
    labels = np.concatenate([np.repeat(edges[:1], rows[0], 0), labels, np.repeat(edges[1:], rows[1], 0)])
    out = {**small, "image": torch.from_numpy(image), "labels": torch.from_numpy(labels)}
    for key in ("depth", "instance"):
        out[key] = F.pad(small[key], (*columns, *rows))
    fx, fy, cx, cy = small["intrinsics"].tolist()
    out["intrinsics"] = torch.tensor([fx, fy, cx + left, cy + top])
    return out


def person_window(sample: dict, ratio: float, generator: torch.Generator | None = None
                  ) -> tuple[int, int, tuple[int, int]] | None:
    """(top, left, (h, w)) of a window `ratio` times the sample's size, centred on a random person
    pixel and moved inside the frame; None when the sample shows no person."""
    rows, columns = torch.nonzero(sample["labels"] == PERSON_CLASS, as_tuple=True)
    if not len(rows):
        return None
    height, width = sample["image"].shape[-2:]
    size = (max(1, round(height * ratio)), max(1, round(width * ratio)))
    pick = int(torch.randint(0, len(rows), (), generator=generator))
    top = min(max(0, int(rows[pick]) - size[0] // 2), height - size[0])
    left = min(max(0, int(columns[pick]) - size[1] // 2), width - size[1])
    return top, left, size


def color_jitter(sample: dict, strength: float, generator: torch.Generator | None = None) -> dict:
    factors = 1 + (torch.rand(3, generator=generator) * 2 - 1) * strength
    image = sample["image"] * factors[0]
    mean = image.mean()
    image = (image - mean) * factors[1] + mean
    grey = image.mean(0, keepdim=True)
    image = (image - grey) * factors[2] + grey
    return {**sample, "image": image.clamp(0, 1)}


class Transform:
    """Callable applying a TransformConfig; randomness from `generator` (default: torch's global RNG).

    compositor: mixes real photographs into samples after the geometry (`hdes.data.composite`).
    """

    def __init__(self, config: TransformConfig = TransformConfig(), compositor=None):
        self.config = config
        self.compositor = compositor

    def __call__(self, sample: dict, generator: torch.Generator | None = None) -> dict:
        c = self.config
        g = generator
        if c.zoom_in and torch.rand((), generator=g) < c.zoom_in:
            ratio = c.zoom_in_min_ratio + (1 - c.zoom_in_min_ratio) * float(torch.rand((), generator=g))
            window = person_window(sample, ratio, g)
            if window is not None:  # the crop, enlarged to the training size (the frame's without --resize)
                size = tuple(c.resize) if c.resize else tuple(sample["image"].shape[-2:])
                sample = resize(crop(sample, window[0], window[1], window[2]), size)
        if c.resize and tuple(sample["image"].shape[-2:]) != tuple(c.resize):
            sample = resize(sample, c.resize)
        if c.crop:
            height, width = sample["image"].shape[-2:]
            ch, cw = c.crop
            if ch > height or cw > width:
                raise ValueError(f"crop {ch}x{cw} is larger than the {height}x{width} image")
            top = int(torch.randint(0, height - ch + 1, (), generator=g))
            left = int(torch.randint(0, width - cw + 1, (), generator=g))
            sample = crop(sample, top, left, c.crop)
        if c.zoom_out and torch.rand((), generator=g) < c.zoom_out:
            height, width = sample["image"].shape[-2:]
            scale = c.zoom_out_min_scale + (1 - c.zoom_out_min_scale) * float(torch.rand((), generator=g))
            top = int(torch.randint(0, height - round(height * scale) + 1, (), generator=g))
            left = int(torch.randint(0, width - round(width * scale) + 1, (), generator=g))
            sample = zoom_out(sample, scale, top, left)
        if c.hflip and torch.rand((), generator=g) < 0.5:
            sample = hflip(sample)
        if self.compositor is not None:
            sample = self.compositor(sample, g)
        if c.color_jitter:
            sample = color_jitter(sample, c.color_jitter, g)
        fx = float(sample["intrinsics"][0])
        scale = depth_scale(fx, sample["image"].shape[-1], c.canonical_focal_ratio)
        return {**sample, "depth_scale": torch.tensor(scale, dtype=torch.float32)}
