"""Bringing depth, labels and predictions to another resolution without mixing invalid pixels."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def resize_depth(depth_m: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Resize ground-truth depth (B, 1, H, W) metres, 0 = invalid, to `size`.

    Downsampling averages the valid pixels of each output cell (a cell with none stays 0);
    upsampling is nearest-neighbour. Invalid pixels never leak into valid ones.
    """
    if tuple(depth_m.shape[-2:]) == tuple(size):
        return depth_m
    if size[0] > depth_m.shape[-2] or size[1] > depth_m.shape[-1]:
        return F.interpolate(depth_m, size=size, mode="nearest")
    valid = (depth_m > 0).to(depth_m.dtype)
    depth_sum = F.adaptive_avg_pool2d(depth_m * valid, size)
    valid_share = F.adaptive_avg_pool2d(valid, size)
    return torch.where(valid_share > 0, depth_sum / valid_share.clamp_min(1e-12), torch.zeros_like(depth_sum))


def resize_labels(labels: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Nearest-neighbour resize of an integer label map (B, H, W) to `size`."""
    if tuple(labels.shape[-2:]) == tuple(size):
        return labels
    return F.interpolate(labels[:, None].float(), size=size, mode="nearest")[:, 0].to(labels.dtype)


def upsample_outputs(outputs: dict[str, torch.Tensor], size: tuple[int, int]) -> dict[str, torch.Tensor]:
    """Bilinearly resize a model's `depth` (B, 1, h, w) and `seg` (B, C, h, w) to `size`."""
    return {
        key: value if tuple(value.shape[-2:]) == tuple(size)
        else F.interpolate(value, size=size, mode="bilinear", align_corners=False)
        for key, value in outputs.items()
    }
