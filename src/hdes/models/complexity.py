"""Parameter and multiply-accumulate counts, measured with torch.utils.flop_counter."""

from __future__ import annotations

import torch
from torch import nn
from torch.utils.flop_counter import FlopCounterMode


def count_parameters(model: nn.Module) -> int:
    """Number of parameters (trainable or not)."""
    return sum(p.numel() for p in model.parameters())


@torch.no_grad()
def count_macs(model: nn.Module, height: int, width: int) -> int:
    """Multiply-accumulates of one forward pass on a (1, 3, height, width) input.

    FlopCounterMode counts convolutions and matrix products (2 FLOPs per MAC); element-wise
    ops, norms and interpolation are not counted, as is usual for MAC tables.
    """
    was_training = model.training
    model.eval()
    image = torch.rand(1, 3, height, width)
    with FlopCounterMode(display=False) as counter:
        model(image)
    model.train(was_training)
    return counter.get_total_flops() // 2
