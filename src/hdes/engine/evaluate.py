"""Evaluation with the paper's protocol, per-person distance errors and a paper-style table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader
from tqdm import tqdm

from ..data.format import MAX_DEPTH_M
from ..deploy.processing import average_with_mirror
from ..metrics import Evaluator
from ..resample import upsample_outputs
from ..visualize import colorize_depth, grid, overlay_instances
from .distributed import Runtime

#: (key, label, as percentage, lower is better)
TABLE_ROWS = (
    ("rmse", "RMSE (m)", False, True), ("delta1", "δ1", True, False), ("people_iou", "People IoU", True, False),
    ("mae", "MAE (m)", False, True), ("absrel", "AbsRel", False, True), ("delta2", "δ2", True, False),
    ("delta3", "δ3", True, False), ("miou", "mIoU", True, False),
    ("person_rmse", "RMSE on person pixels (m)", False, True), ("person_delta1", "δ1 on person pixels", True, False),
    ("person_distance_abs_m", "person distance error, median (m)", False, True),
    ("person_distance_rel", "person distance error, median relative", True, True),
)


def person_distance_errors(pred_m: torch.Tensor, gt_m: torch.Tensor, instance: torch.Tensor
                           ) -> list[tuple[float, float, int]]:
    """(|Δ| m, |Δ| / gt, its frame's index in the batch) per ground-truth person: medians of predicted
    and true depth over the person's pixels with valid ground truth. pred_m, gt_m (B, 1, H, W);
    instance (B, H, W)."""
    errors = []
    for item, (pred_i, gt_i, inst_i) in enumerate(zip(pred_m[:, 0], gt_m[:, 0], instance)):
        for pid in inst_i.unique().tolist():
            if pid in (0, 255):
                continue
            pixels = (inst_i == pid) & (gt_i > 0)
            if pixels.any():
                gt_d = gt_i[pixels].median().item()
                err = abs(pred_i[pixels].median().item() - gt_d)
                errors.append((err, err / gt_d, item))
    return errors


class MirrorAveraged(nn.Module):
    """A depth/segmentation model run on each image and on its mirror image, the two outputs
    averaged (`hdes.deploy.processing.average_with_mirror`): what `Predictor(flip_average=True)` does."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model, self.num_classes = model, model.num_classes

    def forward(self, image: torch.Tensor) -> dict[str, torch.Tensor]:
        outputs, mirror = self.model(image), self.model(image.flip(-1))
        depth, seg = average_with_mirror(outputs["depth"], outputs["seg"], mirror["depth"].flip(-1),
                                         mirror["seg"].flip(-1))
        return {"depth": depth, "seg": seg}


@torch.no_grad()
def metric_outputs(model: nn.Module, batch: dict, device: torch.device, channels_last: bool = False
                   ) -> dict[str, torch.Tensor]:
    """The model's outputs on batch["image"], on the CPU, depth in metres: canonical-camera models'
    depth times the batch's depth_scale (B,)."""
    image = batch["image"].to(device)
    if channels_last:
        image = image.contiguous(memory_format=torch.channels_last)
    outputs = {k: v.float().cpu() for k, v in model(image).items()}
    if "depth_scale" in batch:
        outputs["depth"] = outputs["depth"] * batch["depth_scale"].view(-1, 1, 1, 1)
    return outputs


@torch.no_grad()
def evaluate(model: nn.Module, loader: DataLoader, runtime: Runtime, *, num_classes: int = 2,
             max_depth_m: float = MAX_DEPTH_M, channels_last: bool = False, progress: bool = True,
             per_person: bool = False) -> dict:
    """Metrics over every batch of `loader` (reduced across ranks when distributed); per_person adds
    "person_distance_rel_each", every ground-truth person's relative distance error in loader order,
    and "person_frame_each", the frame each of them is in."""
    was_training = model.training
    model.eval()
    evaluator = Evaluator(num_classes=num_classes, max_depth_m=max_depth_m)
    distances: list[tuple[float, float, str]] = []  # |error| m, relative, frame
    for batch in tqdm(loader, desc="evaluating", unit="batch", leave=False,
                      disable=True if not (progress and runtime.is_main) else None):
        outputs = metric_outputs(model, batch, runtime.device, channels_last)
        evaluator.update(outputs, batch["depth"], batch["labels"])
        pred = upsample_outputs(outputs, tuple(batch["depth"].shape[-2:]))["depth"].clamp(0, max_depth_m)
        distances += [(error, relative, batch["frame"][item]) for error, relative, item in
                      person_distance_errors(pred, batch["depth"], batch["instance"])]
    model.train(was_training)
    if runtime.distributed:
        evaluator.all_reduce()
        gathered: list = [None] * runtime.world
        dist.all_gather_object(gathered, distances)
        distances = [d for part in gathered for d in part]
    results = evaluator.compute()
    results["people"] = len(distances)
    results["person_distance_abs_m"] = float(np.median([d[0] for d in distances])) if distances else None
    results["person_distance_rel"] = float(np.median([d[1] for d in distances])) if distances else None
    if per_person:
        results["person_distance_rel_each"] = [d[1] for d in distances]
        results["person_frame_each"] = [d[2] for d in distances]
    return results


def format_table(results: dict[str, dict], title: str = "Metric") -> str:
    """Markdown table, one column per run (like the paper's tables): {run name: results}."""
    names = list(results)
    lines = [f"| {title} | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for key, label, percent, lower in TABLE_ROWS:
        cells = []
        for name in names:
            value = results[name].get(key)
            cells.append("—" if value is None else (f"{100 * value:.2f} %" if percent else f"{value:.4f}"))
        lines.append(f"| {label} {'↓' if lower else '↑'} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


@torch.no_grad()
def write_figures(model: nn.Module, loader: DataLoader, out: Path, runtime: Runtime, *, count: int = 8,
                  max_depth_m: float = MAX_DEPTH_M) -> list[Path]:
    """Panels like the paper's Fig. 1/5/6: RGB | depth GT | depth prediction | segmentation |
    person-only depth. Invalid ground truth is drawn as 0 (black)."""
    from ..data.format import write_png

    model.eval()
    written: list[Path] = []
    for batch in loader:
        outputs = upsample_outputs(metric_outputs(model, batch, runtime.device), tuple(batch["depth"].shape[-2:]))
        for i in range(len(batch["image"])):
            rgb = (batch["image"][i].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
            pred = outputs["depth"][i, 0].clamp(0, max_depth_m).numpy()
            person = outputs["seg"][i].argmax(0).numpy() == 1
            panels = [rgb, colorize_depth(batch["depth"][i, 0].numpy(), max_depth_m),
                      colorize_depth(pred, max_depth_m), overlay_instances(rgb, person.astype(np.uint8)),
                      colorize_depth(np.where(person, pred, 0.0), max_depth_m)]
            path = Path(out) / f"{batch['frame'][i]}.png"
            write_png(path, grid([panels], labels=["RGB", "depth GT", "depth pred", "segmentation",
                                                   "person depth"]))
            written.append(path)
            if len(written) >= count:
                return written
    return written


def run_evaluation(ckpt: Path, data: Path, *, split: str = "test", json_out: Path | None = None,
                   figures: Path | None = None, batch_size: int = 8, workers: int = 2, device: str = "auto",
                   resize: tuple[int, int] | None = None, use_intrinsics: bool = True, per_person: bool = False,
                   flip_average: bool = False) -> str:
    """`hdes eval`: metrics of a checkpoint on a dataset split; returns the printed table.
    per_person: the JSON also lists every person's distance error (in the dataset's order, so that
    two checkpoints scored on one dataset pair up person by person).

    use_intrinsics False: a canonical-camera model is told nothing about the frames' camera and
    assumes its canonical one (to measure what the intrinsics are worth). flip_average: the model
    as `MirrorAveraged`.
    """
    import json

    from ..canonical_camera import input_focal_ratio
    from ..data.dataset import RGBDPersonDataset
    from ..data.transforms import Transform, TransformConfig
    from .checkpoint import model_from_checkpoint
    from .config import TrainConfig
    from .distributed import resolve_device

    model, checkpoint = model_from_checkpoint(ckpt)
    config = TrainConfig.from_dict(checkpoint["config"])
    runtime = Runtime(resolve_device(device))
    model = (MirrorAveraged(model) if flip_average else model).to(runtime.device)
    size = resize or config.resize
    ratio = input_focal_ratio(config.canonical_focal_ratio, config.resize and config.resize[1], size and size[1])
    dataset = RGBDPersonDataset(data, None if split == "all" else split,
                                transform=Transform(TransformConfig(
                                    False, size, canonical_focal_ratio=ratio if use_intrinsics else None)))
    if len(dataset) == 0:
        raise ValueError(f"{data}: split {split!r} has no frames")
    loader = DataLoader(dataset, batch_size=batch_size, shuffle=False, num_workers=workers)
    results = evaluate(model, loader, runtime, num_classes=model.num_classes, max_depth_m=config.max_depth_m,
                       per_person=per_person)
    results.update({"checkpoint": checkpoint["path"], "data": str(data), "split": split,
                    "model": config.model, "model_options": config.model_options, "flip_average": flip_average})
    if json_out:
        from ..data.format import write_text

        write_text(Path(json_out), json.dumps(results, indent=2, sort_keys=True) + "\n")
    if figures:
        write_figures(model, loader, Path(figures), runtime, max_depth_m=config.max_depth_m)
    name = config.model + "".join(f" {k}={v}" for k, v in config.model_options.items())
    return (f"{checkpoint['path']} on {data} ({split}, {results['images']} images, {results['people']} people)\n"
            + format_table({name: results}))
