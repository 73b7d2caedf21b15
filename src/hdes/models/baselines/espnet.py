"""ESPNet (Mehta et al. 2018), the full encoder-decoder with p=2, q=8.

Encoder: conv 3×3/2 (16) ⊕ image/2 → strided ESP (64) → p ESP → ⊕ image/4 (131)
→ strided ESP (128) → q ESP (256 after concat), stride 8. The decoder works at
`decoder_channels` (the published Cityscapes width, 20) and ends in a ×2 transposed conv:
that last layer emits `1 + num_classes` channels. Output at full input resolution.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..base import DepthSegNet
from ..registry import register

ESP_DILATIONS = (1, 2, 4, 8, 16)


def _bn_prelu(channels: int) -> nn.Sequential:
    return nn.Sequential(nn.BatchNorm2d(channels, eps=1e-3), nn.PReLU(channels))


def _cbr(in_channels: int, out_channels: int, kernel_size: int, stride: int = 1) -> nn.Sequential:
    conv = nn.Conv2d(in_channels, out_channels, kernel_size, stride, (kernel_size - 1) // 2, bias=False)
    return nn.Sequential(conv, *_bn_prelu(out_channels))


class ESPModule(nn.Module):
    """Efficient spatial pyramid: reduce (1×1, or 3×3/2 when strided), split into 5 dilated 3×3
    convs, hierarchical feature fusion (running sums), concat; residual if shapes allow."""

    def __init__(self, in_channels: int, out_channels: int, *, strided: bool = False, residual: bool = True):
        super().__init__()
        branch = out_channels // len(ESP_DILATIONS)
        first = out_channels - branch * (len(ESP_DILATIONS) - 1)
        self.reduce = (nn.Conv2d(in_channels, branch, 3, 2, 1, bias=False) if strided
                       else nn.Conv2d(in_channels, branch, 1, bias=False))
        self.dilated = nn.ModuleList(
            nn.Conv2d(branch, first if index == 0 else branch, 3, 1, d, d, bias=False)
            for index, d in enumerate(ESP_DILATIONS)
        )
        self.residual = residual and not strided and in_channels == out_channels
        self.out = _bn_prelu(out_channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        reduced = self.reduce(x)
        outputs = [conv(reduced) for conv in self.dilated]
        fused = [outputs[0], outputs[1]]
        for branch in outputs[2:]:
            fused.append(fused[-1] + branch)
        combined = torch.cat(fused, dim=1)
        if self.residual:
            combined = combined + x
        return self.out(combined)


class ESPNet(DepthSegNet):
    def __init__(self, num_classes: int = 2, *, p: int = 2, q: int = 8, decoder_channels: int = 20):
        super().__init__(num_classes, input_multiple=8, output_stride=1)
        c = decoder_channels
        self.level1 = _cbr(3, 16, 3, stride=2)
        self.bn_prelu1 = _bn_prelu(16 + 3)
        self.level2_down = ESPModule(16 + 3, 64, strided=True)
        self.level2 = nn.Sequential(*(ESPModule(64, 64) for _ in range(p)))
        self.bn_prelu2 = _bn_prelu(64 + 64 + 3)
        self.level3_down = ESPModule(64 + 64 + 3, 128, strided=True)
        self.level3 = nn.Sequential(*(ESPModule(128, 128) for _ in range(q)))
        self.bn_prelu3 = _bn_prelu(256)
        self.level3_classifier = nn.Conv2d(256, c, 1, bias=False)
        self.up_level3 = nn.Sequential(nn.BatchNorm2d(c, eps=1e-3),
                                       nn.ConvTranspose2d(c, c, 2, stride=2, bias=False), *_bn_prelu(c))
        self.level2_classifier = nn.Conv2d(64 + 64 + 3, c, 1, bias=False)
        self.combine_l2_l3 = nn.Sequential(_bn_prelu(2 * c), ESPModule(2 * c, c, residual=False))
        self.up_level2 = nn.Sequential(nn.ConvTranspose2d(c, c, 2, stride=2, bias=False), *_bn_prelu(c))
        self.combine_l1 = _cbr(16 + 3 + c, c, 3)
        self.classifier = nn.ConvTranspose2d(c, 1 + num_classes, 2, stride=2)

    def predict(self, x: torch.Tensor) -> torch.Tensor:
        image_2 = F.avg_pool2d(x, 3, 2, 1)
        image_4 = F.avg_pool2d(image_2, 3, 2, 1)
        level1 = self.bn_prelu1(torch.cat([self.level1(x), image_2], dim=1))
        level2_0 = self.level2_down(level1)
        level2 = self.bn_prelu2(torch.cat([self.level2(level2_0), level2_0, image_4], dim=1))
        level3_0 = self.level3_down(level2)
        level3 = self.bn_prelu3(torch.cat([level3_0, self.level3(level3_0)], dim=1))
        up3 = self.up_level3(self.level3_classifier(level3))
        up2 = self.up_level2(self.combine_l2_l3(torch.cat([self.level2_classifier(level2), up3], dim=1)))
        return self.classifier(self.combine_l1(torch.cat([up2, level1], dim=1)))


@register("espnet")
def espnet(*, num_classes: int = 2, p: int = 2, q: int = 8, decoder_channels: int = 20) -> ESPNet:
    """ESPNet (full, p=2, q=8) with a depth + segmentation output."""
    return ESPNet(num_classes, p=p, q=q, decoder_channels=decoder_channels)
