"""Atrous Spatial Pyramid Pooling with the paper's three presets."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from .base import upsample_to
from .blocks import DepthwiseSeparable, conv_bn_act


@dataclass(frozen=True)
class ASPPConfig:
    """One ASPP layout.

    rates: dilation of each conv branch; rate 1 is a 1×1 conv, others atrous separable 3×3.
    image_pooling: add DeepLab's global-average-pooling branch.
    concat_input: concatenate the raw backbone features before the 1×1 projection.
    """

    rates: tuple[int, ...]
    image_pooling: bool = False
    concat_input: bool = False


ASPP_PRESETS: dict[str, ASPPConfig] = {
    # The paper's first design (Sec. III-A): rates 1, 3, 6, 9 plus image pooling.
    "original": ASPPConfig(rates=(1, 3, 6, 9), image_pooling=True),
    # The paper's text (Sec. III-C): keep 1 and 9, one rate-5 branch for 3 and 6, and a
    # rate-5 dilated conv in place of the pooling branch.
    "optimized": ASPPConfig(rates=(1, 5, 9, 5)),
    # The authors' released code: rates 1, 5, 9, no pooling, input concatenated.
    "released": ASPPConfig(rates=(1, 5, 9), concat_input=True),
}


class ImagePooling(nn.Module):
    """Global average pool -> 1×1 conv -> BN -> ReLU, broadcast back to the input size."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.project = conv_bn_act(in_channels, out_channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return upsample_to(self.project(self.pool(x)), x)


class ASPP(nn.Module):
    """(B, in_channels, h, w) -> (B, out_channels, h, w) multi-rate context features."""

    def __init__(self, in_channels: int, out_channels: int, config: ASPPConfig):
        super().__init__()
        self.config = config
        branches: list[nn.Module] = [
            conv_bn_act(in_channels, out_channels, 1) if rate == 1
            else DepthwiseSeparable(in_channels, out_channels, dilation=rate)
            for rate in config.rates
        ]
        if config.image_pooling:
            branches.append(ImagePooling(in_channels, out_channels))
        self.branches = nn.ModuleList(branches)
        concat_channels = out_channels * len(branches) + (in_channels if config.concat_input else 0)
        self.project = conv_bn_act(concat_channels, out_channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        features = [branch(x) for branch in self.branches]
        if self.config.concat_input:
            features.append(x)
        return self.project(torch.cat(features, dim=1))


def resolve_aspp(aspp: str | ASPPConfig | None) -> ASPPConfig | None:
    """Preset name, explicit config or None ("w/o ASPP") -> config."""
    if aspp is None or isinstance(aspp, ASPPConfig):
        return aspp
    try:
        return ASPP_PRESETS[aspp]
    except KeyError:
        raise ValueError(f"unknown ASPP preset {aspp!r}; choose one of: {', '.join(ASPP_PRESETS)} or None") from None
