"""Training configuration: the paper's recipes as named presets (docs/PAPER_NOTES.md).

Every field carries its command-line help in `metadata["help"]`; `hdes train` builds one flag
per field from it, so a new option is written once, here.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ..data.format import MAX_DEPTH_M


def _opt(default, help: str, **metadata):
    """A field with a default and its command-line help."""
    if isinstance(default, (dict, list)):
        return field(default_factory=lambda: type(default)(default), metadata={"help": help, **metadata})
    return field(default=default, metadata={"help": help, **metadata})


OPTIMIZERS = ("sgd", "adam", "adamw")
SCHEDULES = ("step", "cosine", "onecycle")
DEPTH_LOSSES = ("paper", "silog")
PRECISIONS = ("fp32", "bf16", "fp16")


@dataclass(frozen=True)
class Recipe:
    optimizer: str = _opt("adam", "optimizer", choices=OPTIMIZERS)
    lr: float = _opt(1e-3, "learning rate (the peak with onecycle)")
    momentum: float = _opt(0.9, "SGD momentum, or Adam's beta1")
    weight_decay: float = _opt(1e-4, "weight decay")
    lr_step_epochs: int = _opt(4, "step schedule: multiply the lr by --lr-gamma every this many epochs")
    lr_gamma: float = _opt(0.5, "step schedule: the factor")
    epochs: int = _opt(8, "epochs")
    batch_size: int = _opt(8, "batch size (over all processes)")
    schedule: str = _opt("step", "learning-rate schedule: step (the paper's), cosine (to 0 over the run) or "
                                 "onecycle (warm-up then cosine)", choices=SCHEDULES)


RECIPES: dict[str, Recipe] = {
    # CAD-60 / CAD-120: SGD, momentum 0.9, wd 1e-4, lr 1e-2 / 10 every 60 epochs, 300 epochs, batch 64
    "cad": Recipe("sgd", 1e-2, 0.9, 1e-4, 60, 0.1, 300, 64),
    # EPFL: Adam, wd 5e-4, lr 5e-4 halved every 100 epochs, 300 epochs, batch 64
    "epfl": Recipe("adam", 5e-4, 0.9, 5e-4, 100, 0.5, 300, 64),
    # small runs on a CPU: a few epochs that still learn
    "quick": Recipe("adam", 1e-3, 0.9, 1e-4, 4, 0.5, 8, 8),
    # long CPU fine-tunes on large randomised sets: AdamW with a one-cycle schedule
    "finetune": Recipe("adamw", 1e-3, 0.9, 1e-2, 1, 1.0, 4, 16, "onecycle"),
}

#: validation metric -> True if higher is better
VAL_METRICS = {"rmse": False, "mae": False, "absrel": False, "delta1": True, "people_iou": True, "miou": True,
               "person_distance_rel": False}


@dataclass(frozen=True)
class TrainConfig:
    data: str = _opt(None, "dataset folder (hdes format)", cli=False)
    mix_data: tuple[str, ...] = _opt((), "more dataset folders whose train splits join --data's in training "
                                         "(validation stays on --data)", cli=False)
    out: str = _opt(None, "run folder to create", cli=False)
    model: str = _opt("hdesnet", "registered model (see `hdes models`)", cli=False)
    model_options: dict = _opt({}, "model options", cli=False)
    recipe: Recipe = _opt(RECIPES["quick"], "optimiser and schedule", cli=False)
    recipe_name: str = _opt("quick", "the recipe the run started from", cli=False)
    seed: int = _opt(0, "data order, augmentation and initialisation")
    workers: int = _opt(2, "data-loading processes")
    device: str = _opt("auto", "auto, cpu, cuda or cuda:N")
    precision: str = _opt("fp32", "autocast: bf16 on CPU or CUDA, fp16 (AMP) on CUDA", choices=PRECISIONS)
    channels_last: bool = _opt(True, "NHWC memory layout")
    sync_bn: bool = _opt(False, "SyncBatchNorm across GPUs")
    resize: tuple[int, int] | None = _opt(None, "resize frames to HxW first (default: native size, as the paper)",
                                          size=True)
    frame_cache: bool = _opt(False, "decode every frame once into memory-mapped arrays at --resize "
                                    "(DATA/cache/HxW, rebuilt when the dataset changes) and train from them")
    frame_cache_size: tuple[int, int] | None = _opt(None, "cache the frames at HxW instead of --resize, e.g. "
                                                          "twice it for sharp --zoom-in crops", size=True)
    crop: tuple[int, int] | None = _opt(None, "random HxW crop after resizing", size=True)
    hflip: bool = _opt(True, "random horizontal flips")
    color_jitter: float = _opt(0.0, "brightness/contrast/saturation jitter")
    zoom_out: float = _opt(0.0, "share of samples shrunk by a random factor into a mirrored canvas of the same "
                                "size, so that small, far people are common (border depth left out of the loss)")
    zoom_out_min_scale: float = _opt(0.3, "smallest shrink factor of --zoom-out")
    zoom_in: float = _opt(0.0, "share of samples cropped around a random person pixel and enlarged to the training "
                               "size before --resize, so that near people cut by the border are common (intrinsics "
                               "follow; sharp with --frame-cache-size larger than --resize)")
    zoom_in_min_ratio: float = _opt(0.5, "smallest side of the --zoom-in crop over the frame's (2x enlargement at 0.5)")
    depth_weight: float = _opt(1.0, "weight of the depth loss")
    seg_weight: float = _opt(1.0, "weight of the segmentation loss")
    person_depth_weight: float = _opt(0.0, "person pixels count 1+W times in the depth loss (0: the paper's)")
    depth_loss: str = _opt("paper", "depth loss: paper (smooth L1 in metres) or silog (scale-invariant log, "
                                    "lambda --silog-lambda)", choices=DEPTH_LOSSES)
    silog_lambda: float = _opt(0.5, "SILog's variance weight lambda")
    person_distance_weight: float = _opt(0.0, "weight of a loss on each person's mean log depth error "
                                              "(every person counts once; 0: off)")
    seg_at_label_size: bool = _opt(False, "segmentation loss on the logits bilinearly upsampled to the labels' "
                                          "size, as they are scored (default: labels shrunk to the output, "
                                          "nearest, as the paper)")
    person_iou_weight: float = _opt(0.0, "weight of a soft person-IoU loss over each batch (0: off)")
    canonical_focal_ratio: float | None = _opt(
        None, "train in a canonical camera of focal length RATIO x image width (depth targets scaled by "
              "f_canonical / f; Kinect v1 is 0.809); default: metric depth as the paper")
    photo_negatives: float = _opt(0.0, "share of samples replaced by a crop of a person-free real photo "
                                       "(all background, no depth)")
    photo_backgrounds: float = _opt(0.0, "share of samples whose background is replaced by a real photo "
                                         "(people kept, background depth left out of the loss)")
    photo_textures: float = _opt(0.0, "share of samples whose people are textured with real-photo crops")
    max_depth_m: float = _opt(MAX_DEPTH_M, "depth range of the metrics (m)")
    val_split: str = _opt("test", "split validated every epoch")
    val_metric: str = _opt("rmse", "picks RUN/best.pt", choices=tuple(VAL_METRICS))
    val_every_steps: int = _opt(0, "also validate every N steps (0: once per epoch)")
    ckpt_every_steps: int = _opt(200, "write RUN/last.pt every N steps")
    keep_validated: bool = _opt(False, "also keep the fp32 weights of every validated step as "
                                       "RUN/steps/stepN.safetensors, to choose a step later on other data")
    init: str | None = _opt(None, "start from a checkpoint's weights", cli=False)

    def __post_init__(self) -> None:
        checks = ((self.val_metric, VAL_METRICS, "--val-metric"), (self.precision, PRECISIONS, "--precision"),
                  (self.recipe.optimizer, OPTIMIZERS, "--optimizer"), (self.recipe.schedule, SCHEDULES, "--schedule"),
                  (self.depth_loss, DEPTH_LOSSES, "--depth-loss"))
        for value, allowed, flag in checks:
            if value not in allowed:
                raise ValueError(f"{flag} {value!r}; choose one of: {', '.join(allowed)}")
        for name in ("photo_negatives", "photo_backgrounds", "photo_textures", "zoom_out", "zoom_in"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"--{name.replace('_', '-')} {getattr(self, name)} must be a share in [0, 1]")
        if self.photo_negatives + self.photo_backgrounds > 1.0:
            raise ValueError("--photo-negatives plus --photo-backgrounds must be at most 1")
        for flag, value in (("--zoom-out-min-scale", self.zoom_out_min_scale), ("--zoom-in-min-ratio", self.zoom_in_min_ratio)):
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{flag} {value} must be in (0, 1]")
        if self.frame_cache_size is not None and not self.frame_cache:
            raise ValueError("--frame-cache-size needs --frame-cache")
        if self.frame_cache and self.resize is None:
            raise ValueError("--frame-cache needs --resize HxW (the size the frames are cached at)")
        if self.canonical_focal_ratio is not None and not self.canonical_focal_ratio > 0:
            raise ValueError(f"--canonical-focal-ratio {self.canonical_focal_ratio} must be positive")

    @property
    def uses_photos(self) -> bool:
        return bool(self.photo_negatives or self.photo_backgrounds or self.photo_textures)

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict) -> TrainConfig:
        data = dict(data)
        known_recipe = {f.name for f in fields(Recipe)}
        data["recipe"] = Recipe(**{k: v for k, v in data["recipe"].items() if k in known_recipe})
        for key in ("resize", "crop", "mix_data"):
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
