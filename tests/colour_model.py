"""A stand-in model for output tests whose answers are written in its input: person where red > 0.5,
depth = 10 m x green. `person_frame` draws frames with people at known distances."""

import numpy as np
import torch
from torch import nn

import hdes


class ColourCodedModel(nn.Module):
    num_classes = 2
    output_stride = 1

    def forward(self, x: torch.Tensor) -> dict:
        """x (B, 3, H, W) in [0, 1] -> depth (B, 1, H, W) m and seg logits (B, 2, H, W)."""
        person = (x[:, :1] - 0.5) * 20
        return {"depth": x[:, 1:2] * 10.0, "seg": torch.cat([torch.zeros_like(person), person], dim=1)}


def colour_predictor() -> "hdes.Predictor":
    return hdes.Predictor(ColourCodedModel())


def person_frame(height: int = 96, width: int = 128, people=((20, 50, 2.0),), background_m: float = 6.0
                 ) -> np.ndarray:
    """(H, W, 3) uint8: a wall at background_m and one box per (x0, x1, distance_m) person, rows 16..H-8."""
    rgb = np.zeros((height, width, 3), np.uint8)
    rgb[..., 1] = round(background_m * 25.5)
    for x0, x1, distance_m in people:
        rgb[16:height - 8, x0:x1, 0] = 255
        rgb[16:height - 8, x0:x1, 1] = round(distance_m * 25.5)
    return rgb
