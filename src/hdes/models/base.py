"""The contract every hdes model follows: RGB in, metric depth and segmentation logits out."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

#: Initial bias of depth output channels (metres): positive, so the final ReLU starts alive.
DEPTH_BIAS_INIT_M = 1.0


class DepthSegNet(nn.Module):
    """Base class of all models: handles input checks, padding, cropping and the output dict.

    `forward(image)` takes `(B, 3, H, W)` float RGB in [0, 1] and returns
    `{"depth": (B, 1, h, w) metres >= 0, "seg": (B, num_classes, h, w) logits}` with
    `(h, w) = output_size(H, W)`, i.e. `ceil(H / output_stride)`.

    Subclasses implement `predict(x)` on inputs padded to a multiple of `input_multiple`,
    returning the joint map `(B, 1 + num_classes, H_pad / output_stride, W_pad / output_stride)`:
    channel 0 is depth before the final ReLU, the rest are segmentation logits. This is the
    one way every baseline is given its two tasks: its final predictor emits one extra channel.
    """

    #: Smallest input side accepted (pixels).
    min_size: int = 32
    #: Submodules that only some options build and that start as initialised when the weights a run
    #: starts from (`hdes train --init`) lack them.
    grown_modules: tuple[str, ...] = ()

    def __init__(self, num_classes: int, *, input_multiple: int, output_stride: int):
        super().__init__()
        if num_classes < 1:
            raise ValueError(f"num_classes must be >= 1, got {num_classes}")
        self.num_classes = num_classes
        self.input_multiple = input_multiple
        self.output_stride = output_stride

    def predict(self, x: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def output_size(self, height: int, width: int) -> tuple[int, int]:
        """Output (h, w) for an input of (height, width) pixels."""
        return math.ceil(height / self.output_stride), math.ceil(width / self.output_stride)

    def forward(self, image: torch.Tensor) -> dict[str, torch.Tensor]:
        self._check_input(image)
        height, width = image.shape[-2:]
        pad_h = -height % self.input_multiple
        pad_w = -width % self.input_multiple
        if pad_h or pad_w:
            image = F.pad(image, (0, pad_w, 0, pad_h), mode="replicate")
        joint = self.predict(image)
        out_h, out_w = self.output_size(height, width)
        joint = joint[..., :out_h, :out_w]
        return {"depth": F.relu(joint[:, :1]), "seg": joint[:, 1:]}

    def _check_input(self, image: torch.Tensor) -> None:
        name = type(self).__name__
        if image.dim() != 4 or image.shape[1] != 3:
            raise ValueError(f"{name} expects (B, 3, H, W) RGB, got shape {tuple(image.shape)}")
        if not image.is_floating_point():
            raise TypeError(f"{name} expects float RGB in [0, 1], got dtype {image.dtype}; divide uint8 by 255")
        height, width = image.shape[-2:]
        if min(height, width) < self.min_size:
            raise ValueError(
                f"{name} needs inputs of at least {self.min_size}x{self.min_size} pixels, got {height}x{width}"
            )


def depth_output_conv(in_channels: int, num_classes: int = 0) -> nn.Conv2d:
    """1×1 conv to `1 + num_classes` channels (depth first), depth bias set to DEPTH_BIAS_INIT_M."""
    conv = nn.Conv2d(in_channels, 1 + num_classes, 1)
    with torch.no_grad():
        conv.bias[0] = DEPTH_BIAS_INIT_M
    return conv


def upsample_to(x: torch.Tensor, like: torch.Tensor | tuple[int, int]) -> torch.Tensor:
    """Bilinearly resize `x` (B, C, h, w) to the spatial size of `like` (a tensor or (H, W))."""
    size = like.shape[-2:] if isinstance(like, torch.Tensor) else like
    return F.interpolate(x, size=tuple(size), mode="bilinear", align_corners=False)
