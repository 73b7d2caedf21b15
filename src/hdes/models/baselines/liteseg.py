"""LiteSeg-MobileNetV2 (Emara et al. 2019): MobileNetV2 + deeper atrous pyramid (DASPP) + light decoder.

MobileNetV2 features (1280 ch, stride 32; 24 ch at stride 4). DASPP: four separable branches
(rates 1, 3, 6, 9; the dilated ones followed by a second separable 3×3) and image pooling, all
96 ch, concatenated with the backbone output (1760 ch) and projected to 96. Decoder: ×8 to
stride 4, concat the 24 low-level channels, two separable 3×3 convs (96), 1×1 classifier
emitting `1 + num_classes`, bilinear ×4. Output at full input resolution.
"""

from __future__ import annotations

import torch
import torchvision
from torch import nn
from torchvision.models.feature_extraction import create_feature_extractor

from ..aspp import ImagePooling
from ..base import DepthSegNet, depth_output_conv, upsample_to
from ..registry import register

DASPP_RATES = (1, 3, 6, 9)


def separable(in_channels: int, out_channels: int, kernel_size: int = 3, dilation: int = 1) -> nn.Sequential:
    """Depthwise conv then pointwise conv, no norm between (LiteSeg's SeparableConv2d)."""
    padding = dilation * (kernel_size - 1) // 2
    return nn.Sequential(
        nn.Conv2d(in_channels, in_channels, kernel_size, 1, padding, dilation, groups=in_channels, bias=False),
        nn.Conv2d(in_channels, out_channels, 1, bias=False),
    )


def _sep_bn_relu(in_channels: int, out_channels: int, kernel_size: int = 3) -> nn.Sequential:
    return nn.Sequential(separable(in_channels, out_channels, kernel_size), nn.BatchNorm2d(out_channels), nn.ReLU())


def _daspp_branch(in_channels: int, out_channels: int, rate: int) -> nn.Sequential:
    if rate == 1:
        return nn.Sequential(separable(in_channels, out_channels, 1), nn.BatchNorm2d(out_channels))
    return nn.Sequential(separable(in_channels, out_channels, 3, rate), nn.BatchNorm2d(out_channels),
                         _sep_bn_relu(out_channels, out_channels))


class LiteSeg(DepthSegNet):
    def __init__(self, num_classes: int = 2, *, channels: int = 96):
        super().__init__(num_classes, input_multiple=32, output_stride=1)
        mobilenet = torchvision.models.mobilenet_v2(weights=None)
        self.backbone = create_feature_extractor(mobilenet, {"features.3": "low", "features.18": "high"})
        high, low = 1280, 24
        self.branches = nn.ModuleList(_daspp_branch(high, channels, rate) for rate in DASPP_RATES)
        self.pooling = ImagePooling(high, channels)
        self.project = _sep_bn_relu(high + channels * (len(DASPP_RATES) + 1), channels, 1)
        self.decoder = nn.Sequential(_sep_bn_relu(channels + low, channels), _sep_bn_relu(channels, channels))
        self.out = depth_output_conv(channels, num_classes)

    def predict(self, x: torch.Tensor) -> torch.Tensor:
        features = self.backbone(x)
        high, low = features["high"], features["low"]
        pyramid = [high, *(branch(high) for branch in self.branches), self.pooling(high)]
        context = upsample_to(self.project(torch.cat(pyramid, dim=1)), low)
        return upsample_to(self.out(self.decoder(torch.cat([context, low], dim=1))), x)


@register("liteseg")
def liteseg(*, num_classes: int = 2, channels: int = 96) -> LiteSeg:
    """LiteSeg-MobileNetV2 with a depth + segmentation output."""
    return LiteSeg(num_classes, channels=channels)
