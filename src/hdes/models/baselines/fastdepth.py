"""FastDepth (Wofk et al. 2019), MobileNet-NNConv5 with additive skips, unpruned.

MobileNetV1 encoder (stride 32, 1024 ch); five decoder stages of depthwise 5×5 + pointwise
conv then nearest ×2 upsampling (1024→512→256→128→64→32); encoder layers 5, 3 and 1 are
added after decoder stages 2, 3 and 4. Output at full input resolution.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..backbones import MobileNetV1
from ..base import DepthSegNet, depth_output_conv
from ..blocks import DepthwiseSeparable
from ..registry import register

DECODER_CHANNELS = (512, 256, 128, 64, 32)
#: decoder stage (1-based) -> encoder layer whose output is added after it
SKIPS = {2: 5, 3: 3, 4: 1}


class FastDepth(DepthSegNet):
    def __init__(self, num_classes: int = 2):
        super().__init__(num_classes, input_multiple=32, output_stride=1)
        self.encoder = MobileNetV1()
        stages, in_channels = [], self.encoder.out_channels
        for out_channels in DECODER_CHANNELS:
            stages.append(DepthwiseSeparable(in_channels, out_channels, kernel_size=5))
            in_channels = out_channels
        self.decoder = nn.ModuleList(stages)
        self.out = depth_output_conv(in_channels, num_classes)

    def predict(self, x: torch.Tensor) -> torch.Tensor:
        skips = {}
        for index, layer in enumerate(self.encoder):
            x = layer(x)
            if index in SKIPS.values():
                skips[index] = x
        for stage, layer in enumerate(self.decoder, start=1):
            x = F.interpolate(layer(x), scale_factor=2, mode="nearest")
            if stage in SKIPS:
                x = x + skips[SKIPS[stage]]
        return self.out(x)


@register("fastdepth")
def fastdepth(*, num_classes: int = 2) -> FastDepth:
    """FastDepth (MobileNet-NNConv5, additive skips) with a depth + segmentation output."""
    return FastDepth(num_classes)
