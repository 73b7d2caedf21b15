"""Encoders that return a low-level (stride 4) and a high-level (stride 16 or 32) feature map.

MobileNetV1 is defined here (torchvision has none); the other backbones come from
torchvision, with their feature taps picked by node name. All are randomly initialised:
nothing is downloaded.
"""

from __future__ import annotations

import torch
import torchvision
from torch import nn
from torchvision.models.feature_extraction import create_feature_extractor

from .blocks import DepthwiseSeparable, conv_bn_act

BACKBONES = ("mobilenet_v1", "mobilenet_v2", "resnet18", "resnet50", "vgg16")

#: MobileNetV1 depthwise-separable blocks after the stem: (output channels, stride).
MOBILENET_V1_BLOCKS = (
    (64, 1), (128, 2), (128, 1), (256, 2), (256, 1), (512, 2),
    (512, 1), (512, 1), (512, 1), (512, 1), (512, 1), (1024, 2), (1024, 1),
)


def _scaled(channels: int, width_mult: float) -> int:
    return max(8, int(channels * width_mult + 4) // 8 * 8)


class MobileNetV1(nn.Sequential):
    """MobileNetV1 feature layers (Howard et al. 2017): stem conv + 13 depthwise-separable blocks.

    `layers[i]` is layer i (0 = stem). (B, 3, H, W) -> (B, 1024·width, H/32, W/32), ReLU6.
    With `output_stride=16` the last stride-2 block keeps stride 1 and dilates by 2.
    """

    def __init__(self, width_mult: float = 1.0, output_stride: int = 32):
        if output_stride not in (16, 32):
            raise ValueError(f"output_stride must be 16 or 32, got {output_stride}")
        in_channels = _scaled(32, width_mult)
        layers: list[nn.Module] = [conv_bn_act(3, in_channels, 3, stride=2, activation=nn.ReLU6)]
        layer_channels = [in_channels]
        stride_so_far, dilation = 2, 1
        for channels, stride in MOBILENET_V1_BLOCKS:
            if stride == 2 and stride_so_far == output_stride:
                stride, dilation = 1, dilation * 2
            stride_so_far *= stride
            out_channels = _scaled(channels, width_mult)
            layers.append(DepthwiseSeparable(in_channels, out_channels, stride=stride, dilation=dilation,
                                             activation=nn.ReLU6))
            in_channels = out_channels
            layer_channels.append(out_channels)
        super().__init__(*layers)
        self.layer_channels = tuple(layer_channels)
        self.out_channels = in_channels


class Backbone(nn.Module):
    """Wraps an encoder: `forward(x) -> (low (B, low_channels, H/4, W/4), high (B, high_channels, H/s, W/s))`."""

    def __init__(self, body: nn.Module, low_channels: int, high_channels: int, output_stride: int):
        super().__init__()
        self.body = body
        self.low_channels = low_channels
        self.high_channels = high_channels
        self.output_stride = output_stride

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.body(x)
        return features["low"], features["high"]


class _TappedSequential(nn.Module):
    """Runs a Sequential and returns the outputs of two of its layers by index."""

    def __init__(self, layers: nn.Sequential, low_index: int):
        super().__init__()
        self.layers = layers
        self.low_index = low_index

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        low = x
        for index, layer in enumerate(self.layers):
            x = layer(x)
            if index == self.low_index:
                low = x
        return {"low": low, "high": x}


def _dilate_mobilenet_v2(model: torchvision.models.MobileNetV2) -> None:
    """Turn MobileNetV2's last stride-2 stage (features 14-17) into stride 1, dilation 2."""
    for index in range(14, 18):
        depthwise = model.features[index].conv[1][0]
        depthwise.stride = (1, 1)
        depthwise.dilation = (2, 2)
        depthwise.padding = (2, 2)


def _dilate_resnet_layer4(model: torchvision.models.ResNet) -> None:
    """Stride 1, dilation 2 in layer4 (torchvision's BasicBlock refuses `replace_stride_with_dilation`)."""
    for index, block in enumerate(model.layer4):
        for conv in (m for m in block.modules() if isinstance(m, nn.Conv2d)):
            conv.stride = (1, 1)
            if conv.kernel_size == (3, 3) and not (index == 0 and conv is block.conv1):
                conv.dilation, conv.padding = (2, 2), (2, 2)


def build_backbone(name: str = "mobilenet_v1", *, width_mult: float = 1.0, output_stride: int = 32) -> Backbone:
    """Build a backbone by name; `width_mult` applies to the MobileNets only."""
    if output_stride not in (16, 32):
        raise ValueError(f"output_stride must be 16 or 32, got {output_stride}")
    if name == "mobilenet_v1":
        body = MobileNetV1(width_mult, output_stride)
        return Backbone(_TappedSequential(body, low_index=3), body.layer_channels[3], body.out_channels, output_stride)
    if name == "mobilenet_v2":
        model = torchvision.models.mobilenet_v2(weights=None, width_mult=width_mult)
        if output_stride == 16:
            _dilate_mobilenet_v2(model)
        low = model.features[3].out_channels
        high = model.features[18][0].out_channels
        body = create_feature_extractor(model, {"features.3": "low", "features.18": "high"})
        return Backbone(body, low, high, output_stride)
    if name in ("resnet18", "resnet50"):
        model = getattr(torchvision.models, name)(weights=None)
        if output_stride == 16:
            _dilate_resnet_layer4(model)
        expansion = 4 if name == "resnet50" else 1
        body = create_feature_extractor(model, {"layer1": "low", "layer4": "high"})
        return Backbone(body, 64 * expansion, 512 * expansion, output_stride)
    if name == "vgg16":
        model = torchvision.models.vgg16(weights=None)
        high_node = "features.30" if output_stride == 32 else "features.29"
        body = create_feature_extractor(model, {"features.9": "low", high_node: "high"})
        return Backbone(body, 128, 512, output_stride)
    raise ValueError(f"unknown backbone {name!r}; choose one of: {', '.join(BACKBONES)}")
