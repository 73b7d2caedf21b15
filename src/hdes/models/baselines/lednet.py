"""LEDNet (Wang et al. 2019): split-shuffle-non-bottleneck encoder + attention pyramid decoder.

Encoder (stride 8): downsample 3→32, 3 SS-nbt; downsample →64, 2 SS-nbt; downsample →128,
8 SS-nbt dilated 1,2,5,9,2,5,9,17. Decoder: the attention pyramid network (APN) whose
output width is `1 + num_classes`, then bilinear ×8. Output at full input resolution.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..base import DepthSegNet, upsample_to
from ..blocks import conv_bn_act
from ..registry import register

STAGE3_DILATIONS = (1, 2, 5, 9, 2, 5, 9, 17)


class Downsampler(nn.Module):
    """ERFNet downsampler: concat(conv 3×3/2 to out-in channels, max-pool /2) -> BN -> ReLU."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels - in_channels, 3, 2, 1)
        self.pool = nn.MaxPool2d(2, 2)
        self.bn = nn.BatchNorm2d(out_channels, eps=1e-3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.bn(torch.cat([self.conv(x), self.pool(x)], dim=1)))


def _factorised_pair(channels: int, dilation: int, first: str) -> nn.Sequential:
    """3×1 and 1×3 convs (order set by `first`), ReLU between, BN after."""
    vertical = nn.Conv2d(channels, channels, (3, 1), padding=(dilation, 0), dilation=(dilation, 1))
    horizontal = nn.Conv2d(channels, channels, (1, 3), padding=(0, dilation), dilation=(1, dilation))
    pair = (vertical, horizontal) if first == "vertical" else (horizontal, vertical)
    return nn.Sequential(pair[0], nn.ReLU(inplace=True), pair[1], nn.BatchNorm2d(channels, eps=1e-3))


class SSnbt(nn.Module):
    """Split-shuffle non-bottleneck: two factorised branches on channel halves, residual, shuffle."""

    def __init__(self, channels: int, dilation: int, dropout: float):
        super().__init__()
        half = channels // 2
        self.left = nn.Sequential(_factorised_pair(half, 1, "vertical"), nn.ReLU(inplace=True),
                                  _factorised_pair(half, dilation, "vertical"))
        self.right = nn.Sequential(_factorised_pair(half, 1, "horizontal"), nn.ReLU(inplace=True),
                                   _factorised_pair(half, dilation, "horizontal"))
        self.dropout = nn.Dropout2d(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        left, right = x.chunk(2, dim=1)
        out = torch.cat([self.dropout(self.left(left)), self.dropout(self.right(right))], dim=1)
        out = F.relu(x + out)
        batch, channels, height, width = out.shape
        return out.view(batch, 2, channels // 2, height, width).transpose(1, 2).reshape(batch, channels, height, width)


class APN(nn.Module):
    """Attention pyramid network: a 3-level pyramid attention map times a 1×1 projection,
    plus a global-pooling branch. (B, in, h, w) -> (B, out, h, w)."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.global_branch = nn.Sequential(nn.AdaptiveAvgPool2d(1), conv_bn_act(in_channels, out_channels, 1))
        self.mid = conv_bn_act(in_channels, out_channels, 1)
        self.down1 = conv_bn_act(in_channels, 1, 7, stride=2)
        self.down2 = conv_bn_act(1, 1, 5, stride=2)
        self.down3 = nn.Sequential(conv_bn_act(1, 1, 3, stride=2), conv_bn_act(1, 1, 3))
        self.conv2 = conv_bn_act(1, 1, 5)
        self.conv1 = conv_bn_act(1, 1, 7)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1 = self.down1(x)
        x2 = self.down2(x1)
        x3 = self.down3(x2)
        attention = upsample_to(self.conv2(x2) + upsample_to(x3, x2), x1)
        attention = upsample_to(attention + self.conv1(x1), x)
        return attention * self.mid(x) + upsample_to(self.global_branch(x), x)


class LEDNet(DepthSegNet):
    def __init__(self, num_classes: int = 2):
        super().__init__(num_classes, input_multiple=8, output_stride=1)
        layers: list[nn.Module] = [Downsampler(3, 32)]
        layers += [SSnbt(32, 1, 0.03) for _ in range(3)]
        layers += [Downsampler(32, 64)] + [SSnbt(64, 1, 0.03) for _ in range(2)]
        layers += [Downsampler(64, 128)] + [SSnbt(128, d, 0.3) for d in STAGE3_DILATIONS]
        self.encoder = nn.Sequential(*layers)
        self.decoder = APN(128, 1 + num_classes)

    def predict(self, x: torch.Tensor) -> torch.Tensor:
        return upsample_to(self.decoder(self.encoder(x)), x)


@register("lednet")
def lednet(*, num_classes: int = 2) -> LEDNet:
    """LEDNet with a depth + segmentation output."""
    return LEDNet(num_classes)
