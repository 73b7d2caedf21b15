"""HDES-Net (An et al.): MobileNetV1 + ASPP encoder, stride-4 decoder, depth and segmentation branches.

    RGB (B,3,H,W) ─ backbone ─ high (1024, H/32) ─ ASPP ─ 96 ─ upsample ×8 ─┐
                        └──── low (128, H/4) ────────────────────────────┴─ concat
      ─ 2× DWSep 3×3 → 96 ─┬─ seg branch:   DWSep 3×3 → s ──────── 1×1 → classes ─┐
                           └─ depth branch: DWSep 3×3 → d (+ s if fuse) ─ 1×1 → 1 ──┴─ upsample ×2
      → depth (B,1,H/2,W/2) metres, seg (B,classes,H/2,W/2) logits
"""

from __future__ import annotations

import torch
from torch import nn

from .aspp import ASPP, ASPPConfig, resolve_aspp
from .backbones import build_backbone
from .base import DepthSegNet, depth_output_conv, upsample_to
from .blocks import DepthwiseSeparable, conv_bn_act
from .registry import register


class HDESNet(DepthSegNet):
    """HDES-Net. Output at half the input resolution; inputs padded to a multiple of 4."""

    def __init__(
        self,
        num_classes: int = 2,
        *,
        backbone: str = "mobilenet_v1",
        width_mult: float = 1.0,
        aspp: str | ASPPConfig | None = "optimized",
        fuse: bool = True,
        output_stride: int = 32,
        channels: int = 96,
    ):
        super().__init__(num_classes, input_multiple=4, output_stride=2)
        self.backbone = build_backbone(backbone, width_mult=width_mult, output_stride=output_stride)
        aspp_config = resolve_aspp(aspp)
        high = self.backbone.high_channels
        # "w/o ASPP": a 1×1 projection stands in for the pyramid so the decoder is unchanged.
        self.context = ASPP(high, channels, aspp_config) if aspp_config else conv_bn_act(high, channels, 1)
        self.decoder = nn.Sequential(
            DepthwiseSeparable(channels + self.backbone.low_channels, channels),
            DepthwiseSeparable(channels, channels),
        )
        self.fuse = fuse
        self.seg_features = DepthwiseSeparable(channels, channels)
        self.depth_features = DepthwiseSeparable(channels, channels)
        self.seg_out = nn.Conv2d(channels, num_classes, 1)
        self.depth_out = depth_output_conv(channels)

    def predict(self, x: torch.Tensor) -> torch.Tensor:
        low, high = self.backbone(x)
        context = upsample_to(self.context(high), low)
        merged = self.decoder(torch.cat([context, low], dim=1))
        seg = self.seg_features(merged)
        depth = self.depth_features(merged)
        if self.fuse:
            depth = depth + seg
        joint = torch.cat([self.depth_out(depth), self.seg_out(seg)], dim=1)
        return upsample_to(joint, (2 * joint.shape[-2], 2 * joint.shape[-1]))


@register("hdesnet")
def hdesnet(
    *,
    num_classes: int = 2,
    backbone: str = "mobilenet_v1",
    width_mult: float = 1.0,
    aspp: str | None = "optimized",
    fuse: bool = True,
    output_stride: int = 32,
    channels: int = 96,
) -> HDESNet:
    """HDES-Net; the defaults are the paper's optimized configuration.

    aspp: "optimized" (paper text), "original" (1, 3, 6, 9 + pooling), "released" (authors' code)
    or None (w/o ASPP). fuse: add semantic-branch features into the depth branch.
    backbone: mobilenet_v1, mobilenet_v2, resnet18, resnet50 or vgg16. output_stride: 32 or 16.
    """
    return HDESNet(num_classes, backbone=backbone, width_mult=width_mult, aspp=aspp, fuse=fuse,
                   output_stride=output_stride, channels=channels)


#: The paper's ablations and backbone variants, as options of `hdesnet`.
VARIANTS: dict[str, dict[str, object]] = {
    "hdesnet": {},
    "hdesnet-no-aspp": {"aspp": None},
    "hdesnet-no-fuse": {"fuse": False},
    "hdesnet-aspp-original": {"aspp": "original"},
    "hdesnet-aspp-released": {"aspp": "released"},
    "hdesnet-os16": {"output_stride": 16},
    "hdesnet-mobilenet_v2": {"backbone": "mobilenet_v2"},
    "hdesnet-resnet18": {"backbone": "resnet18"},
    "hdesnet-resnet50": {"backbone": "resnet50"},
    "hdesnet-vgg16": {"backbone": "vgg16"},
}
