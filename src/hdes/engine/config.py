"""Training configuration: the paper's recipes as named presets (docs/PAPER_NOTES.md, "Recipes")."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ..data.format import MAX_DEPTH_M


@dataclass(frozen=True)
class Recipe:
    optimizer: str  # "sgd" or "adam"
    lr: float
    momentum: float  # SGD momentum, or Adam's beta1
    weight_decay: float
    lr_step_epochs: int  # multiply the lr by lr_gamma every this many epochs
    lr_gamma: float
    epochs: int
    batch_size: int


RECIPES: dict[str, Recipe] = {
    # CAD-60 / CAD-120: SGD, momentum 0.9, wd 1e-4, lr 1e-2 / 10 every 60 epochs, 300 epochs, batch 64
    "cad": Recipe("sgd", 1e-2, 0.9, 1e-4, 60, 0.1, 300, 64),
    # EPFL: Adam, wd 5e-4, lr 5e-4 halved every 100 epochs, 300 epochs, batch 64
    "epfl": Recipe("adam", 5e-4, 0.9, 5e-4, 100, 0.5, 300, 64),
    # small runs on a CPU: a few epochs that still learn
    "quick": Recipe("adam", 1e-3, 0.9, 1e-4, 4, 0.5, 8, 8),
}

#: validation metric -> True if higher is better
VAL_METRICS = {"rmse": False, "mae": False, "absrel": False, "delta1": True, "people_iou": True, "miou": True}


@dataclass(frozen=True)
class TrainConfig:
    data: str
    out: str
    model: str = "hdesnet"
    model_options: dict = field(default_factory=dict)
    recipe: Recipe = RECIPES["quick"]
    recipe_name: str = "quick"
    seed: int = 0
    workers: int = 2
    device: str = "auto"  # auto, cpu, cuda, cuda:N
    precision: str = "fp32"  # fp32, bf16 (CPU or CUDA autocast), fp16 (CUDA AMP)
    channels_last: bool = True
    sync_bn: bool = False
    resize: tuple[int, int] | None = None  # (H, W); None = native size, as the paper
    crop: tuple[int, int] | None = None
    hflip: bool = True
    color_jitter: float = 0.0
    depth_weight: float = 1.0
    seg_weight: float = 1.0
    person_depth_weight: float = 0.0
    max_depth_m: float = MAX_DEPTH_M
    val_split: str = "test"
    val_metric: str = "rmse"
    ckpt_every_steps: int = 200
    init: str | None = None  # a checkpoint whose weights start the run

    def __post_init__(self) -> None:
        if self.val_metric not in VAL_METRICS:
            raise ValueError(f"--val-metric {self.val_metric!r}; choose one of: {', '.join(VAL_METRICS)}")
        if self.precision not in ("fp32", "bf16", "fp16"):
            raise ValueError(f"--precision {self.precision!r}; choose fp32, bf16 or fp16")
        if self.recipe.optimizer not in ("sgd", "adam"):
            raise ValueError(f"optimizer {self.recipe.optimizer!r}; choose sgd or adam")

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict) -> TrainConfig:
        data = dict(data)
        data["recipe"] = Recipe(**data["recipe"])
        for key in ("resize", "crop"):
            if data.get(key) is not None:
                data[key] = tuple(data[key])
        known = {f.name for f in fields(TrainConfig)}
        return TrainConfig(**{k: v for k, v in data.items() if k in known})

    def save(self, path: Path) -> None:
        from ..data.format import write_text

        write_text(path, json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n")


def resolve_recipe(name: str, **overrides) -> Recipe:
    """A named recipe with some fields replaced (None values are ignored)."""
    try:
        recipe = RECIPES[name]
    except KeyError:
        raise ValueError(f"unknown recipe {name!r}; choose one of: {', '.join(RECIPES)}") from None
    return replace(recipe, **{k: v for k, v in overrides.items() if v is not None})
