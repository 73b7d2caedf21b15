"""Small convolutional building blocks shared by every model in `hdes.models`."""

from __future__ import annotations

from torch import nn


def conv_bn_act(
    in_channels: int,
    out_channels: int,
    kernel_size: int = 3,
    *,
    stride: int = 1,
    dilation: int = 1,
    groups: int = 1,
    activation: type[nn.Module] | None = nn.ReLU,
) -> nn.Sequential:
    """Conv (no bias) -> BatchNorm -> activation, 'same' padding for odd kernels."""
    padding = dilation * (kernel_size - 1) // 2
    layers: list[nn.Module] = [
        nn.Conv2d(in_channels, out_channels, kernel_size, stride, padding, dilation, groups, bias=False),
        nn.BatchNorm2d(out_channels),
    ]
    if activation is not None:
        layers.append(activation(inplace=True) if activation in (nn.ReLU, nn.ReLU6) else activation())
    return nn.Sequential(*layers)


class DepthwiseSeparable(nn.Sequential):
    """Depthwise k×k conv + BN + act, then pointwise 1×1 conv + BN + act (MobileNetV1 block).

    (B, in_channels, H, W) -> (B, out_channels, H/stride, W/stride).
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int = 3,
        *,
        stride: int = 1,
        dilation: int = 1,
        activation: type[nn.Module] = nn.ReLU,
    ):
        super().__init__(
            conv_bn_act(in_channels, in_channels, kernel_size, stride=stride, dilation=dilation,
                        groups=in_channels, activation=activation),
            conv_bn_act(in_channels, out_channels, 1, activation=activation),
        )
