"""DFANet-A (Li et al. 2019): three cascaded Xception-A backbones with deep feature aggregation.

Backbone A: conv 3×3/2 (8), enc2 (4 blocks, 48), enc3 (6 blocks, 96), enc4 (4 blocks, 192),
fc attention. Backbones b and c re-run the encoder stages on the previous backbone's
upsampled output concatenated with its stage features (sub-network and sub-stage
aggregation). Decoder: enc2 of each backbone and the three attention outputs reduced to
32 ch, upsampled to stride 4 and summed; a 1×1 classifier emits `1 + num_classes`; bilinear ×4.
Total encoder stride 64. Output at full input resolution.
"""

from __future__ import annotations

import torch
from torch import nn

from ..base import DepthSegNet, depth_output_conv, upsample_to
from ..blocks import conv_bn_act
from ..registry import register

STAGE_CHANNELS = (48, 96, 192)
STAGE_BLOCKS = (4, 6, 4)
#: width of the fully connected attention layer (the ImageNet classifier width in the paper)
FC_ATTENTION_WIDTH = 1000
DECODER_CHANNELS = 32


def _separable(in_channels: int, out_channels: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_channels, in_channels, 3, stride, 1, groups=in_channels, bias=False),
        nn.BatchNorm2d(in_channels),
        nn.Conv2d(in_channels, out_channels, 1, bias=False),
        nn.BatchNorm2d(out_channels),
    )


class XceptionBlock(nn.Module):
    """Three separable 3×3 convs (out/4, out/4, out; the last strided) plus a residual."""

    def __init__(self, in_channels: int, out_channels: int, stride: int = 1):
        super().__init__()
        inner = out_channels // 4
        self.body = nn.Sequential(
            _separable(in_channels, inner), nn.ReLU(),
            _separable(inner, inner), nn.ReLU(),
            _separable(inner, out_channels, stride),
        )
        self.skip = (nn.Identity() if in_channels == out_channels and stride == 1
                     else conv_bn_act(in_channels, out_channels, 1, stride=stride, activation=None))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.body(x) + self.skip(x))


def _stage(in_channels: int, out_channels: int, blocks: int) -> nn.Sequential:
    return nn.Sequential(XceptionBlock(in_channels, out_channels, 2),
                         *(XceptionBlock(out_channels, out_channels) for _ in range(blocks - 1)))


class FCAttention(nn.Module):
    """Global pool -> FC (1000) -> 1×1 conv + BN + ReLU -> channel weights multiplying the input."""

    def __init__(self, channels: int):
        super().__init__()
        self.fc = nn.Linear(channels, FC_ATTENTION_WIDTH, bias=False)
        self.conv = conv_bn_act(FC_ATTENTION_WIDTH, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weights = self.fc(x.mean(dim=(2, 3)))[:, :, None, None]
        return x * self.conv(weights)


class XceptionA(nn.Module):
    """One backbone pass: (B, in_channels, H/2, W/2) -> (enc2, enc3, enc4, attention) features.

    With `aggregate`, stages 3 and 4 also take the previous backbone's stage 3 and 4 outputs.
    """

    def __init__(self, in_channels: int, aggregate: bool):
        super().__init__()
        c2, c3, c4 = STAGE_CHANNELS
        n2, n3, n4 = STAGE_BLOCKS
        self.aggregate = aggregate
        self.enc2 = _stage(in_channels, c2, n2)
        self.enc3 = _stage(c2 + (c3 if aggregate else 0), c3, n3)
        self.enc4 = _stage(c3 + (c4 if aggregate else 0), c4, n4)
        self.attention = FCAttention(c4)

    def forward(self, x: torch.Tensor, previous: tuple[torch.Tensor, ...] | None = None):
        enc2 = self.enc2(x)
        enc3 = self.enc3(torch.cat([enc2, previous[1]], dim=1) if self.aggregate else enc2)
        enc4 = self.enc4(torch.cat([enc3, previous[2]], dim=1) if self.aggregate else enc3)
        return enc2, enc3, enc4, self.attention(enc4)


class DFANet(DepthSegNet):
    def __init__(self, num_classes: int = 2):
        super().__init__(num_classes, input_multiple=64, output_stride=1)
        c2, _, c4 = STAGE_CHANNELS
        self.stem = conv_bn_act(3, 8, 3, stride=2)
        self.backbone_a = XceptionA(8, aggregate=False)
        self.backbone_b = XceptionA(c4 + c2, aggregate=True)
        self.backbone_c = XceptionA(c4 + c2, aggregate=True)
        self.reduce_enc2 = nn.ModuleList(conv_bn_act(c2, DECODER_CHANNELS, 1) for _ in range(3))
        self.reduce_attention = nn.ModuleList(conv_bn_act(c4, DECODER_CHANNELS, 1) for _ in range(3))
        self.merge = conv_bn_act(DECODER_CHANNELS, DECODER_CHANNELS, 1)
        self.out = depth_output_conv(DECODER_CHANNELS, num_classes)

    def predict(self, x: torch.Tensor) -> torch.Tensor:
        a = self.backbone_a(self.stem(x))
        b = self.backbone_b(torch.cat([upsample_to(a[3], a[0]), a[0]], dim=1), a)
        c = self.backbone_c(torch.cat([upsample_to(b[3], b[0]), b[0]], dim=1), b)
        passes = (a, b, c)
        stride4 = passes[0][0]
        merged = self.merge(sum(upsample_to(reduce(p[0]), stride4) for reduce, p in zip(self.reduce_enc2, passes)))
        merged = merged + sum(upsample_to(reduce(p[3]), stride4)
                              for reduce, p in zip(self.reduce_attention, passes))
        return upsample_to(self.out(merged), x)


@register("dfanet")
def dfanet(*, num_classes: int = 2) -> DFANet:
    """DFANet-A with a depth + segmentation output."""
    return DFANet(num_classes)
