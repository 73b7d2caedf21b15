"""One row of the `hdes models` table: parameters, MACs and output shapes of a model."""

from __future__ import annotations

from dataclasses import dataclass, field

from .complexity import count_macs, count_parameters
from .registry import build


@dataclass(frozen=True)
class ModelSummary:
    name: str
    options: dict[str, object]
    parameters: int
    #: "HxW" -> giga multiply-accumulates of one frame
    gmacs: dict[str, float] = field(default_factory=dict)
    #: "HxW" -> output (h, w)
    output_hw: dict[str, tuple[int, int]] = field(default_factory=dict)


def parse_size(text: str) -> tuple[int, int]:
    """'240x320' -> (240, 320): height by width, in pixels."""
    try:
        height, width = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size {text!r} is not HxW, e.g. 240x320") from None
    if height < 1 or width < 1:
        raise ValueError(f"size {text!r}: height and width must be positive, e.g. 240x320")
    return height, width


def summarize(name: str, sizes: list[tuple[int, int]], model_name: str | None = None,
              **model_options: object) -> ModelSummary:
    """Build `model_name` (default `name`) with `model_options` and measure it at each size."""
    model = build(model_name or name, **model_options)
    gmacs, output_hw = {}, {}
    for height, width in sizes:
        key = f"{height}x{width}"
        gmacs[key] = count_macs(model, height, width) / 1e9
        output_hw[key] = model.output_size(height, width)
    return ModelSummary(name, dict(model_options), count_parameters(model), gmacs, output_hw)
