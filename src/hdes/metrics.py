"""The paper's metrics (docs/PAPER_NOTES.md, "Metrics"): per-image depth errors, People IoU.

Depth errors are computed per image over valid ground-truth pixels (gt > 0) in metres and
averaged over the images with at least one valid pixel; the dataset RMSE is
sqrt(mean of per-image MSE). IoU comes from one confusion matrix over the whole set.
Meters hold sums only, so `all_reduce()` combines them across processes exactly.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.distributed as dist

from .data.format import MAX_DEPTH_M, PERSON_CLASS
from .losses import IGNORE_INDEX
from .resample import upsample_outputs

#: Per-image quantities a DepthMeter sums; "mse" becomes the dataset RMSE.
DEPTH_TERMS = ("mse", "mae", "absrel", "delta1", "delta2", "delta3")


def depth_errors(pred_m: torch.Tensor, gt_m: torch.Tensor) -> dict[str, torch.Tensor]:
    """Errors of one image from its valid pixels: pred_m and gt_m are 1-D, gt_m > 0, metres.

    Returns mse (m²), rmse, mae (m), absrel, and delta1..3: the share of pixels with
    max(pred/gt, gt/pred) < 1.25**k (a zero prediction counts as a miss).
    """
    pred_m, gt_m = pred_m.double(), gt_m.double()
    diff = pred_m - gt_m
    mse = (diff**2).mean()
    ratio = torch.maximum(pred_m / gt_m, gt_m / pred_m.clamp_min(1e-12))
    errors = {"mse": mse, "rmse": mse.sqrt(), "mae": diff.abs().mean(), "absrel": (diff.abs() / gt_m).mean()}
    for k in (1, 2, 3):
        errors[f"delta{k}"] = (ratio < 1.25**k).double().mean()
    return errors


class DepthMeter:
    """Accumulates per-image depth errors over a dataset."""

    def __init__(self) -> None:
        self.sums = torch.zeros(len(DEPTH_TERMS) + 1, dtype=torch.float64)  # last slot: image count

    def update(self, pred_m: torch.Tensor, gt_m: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        """pred_m, gt_m (B, 1, H, W) metres; optional mask (B, 1, H, W) bool narrows the valid pixels."""
        valid = gt_m > 0
        if mask is not None:
            valid &= mask
        for pred_i, gt_i, valid_i in zip(pred_m, gt_m, valid):
            if valid_i.any():
                errors = depth_errors(pred_i[valid_i], gt_i[valid_i])
                self.sums += torch.stack([errors[t].cpu() for t in DEPTH_TERMS] + [torch.tensor(1.0, dtype=torch.float64)])

    @property
    def images(self) -> int:
        return int(self.sums[-1])

    def all_reduce(self) -> None:
        """Sum the meter across processes (no-op outside torch.distributed)."""
        self.sums = _all_reduce(self.sums)

    def compute(self) -> dict[str, float | None]:
        """rmse, mae, absrel, delta1..3 over the images seen; None if no image had a valid pixel."""
        if self.images == 0:
            return {"rmse": None, "mae": None, "absrel": None, "delta1": None, "delta2": None, "delta3": None}
        means = {t: float(s) / self.images for t, s in zip(DEPTH_TERMS, self.sums)}
        means["rmse"] = math.sqrt(means.pop("mse"))
        return {k: means[k] for k in ("rmse", "mae", "absrel", "delta1", "delta2", "delta3")}


class ConfusionMatrix:
    """Pixel confusion matrix (rows: ground truth, columns: prediction), ignore index skipped."""

    def __init__(self, num_classes: int, ignore_index: int = IGNORE_INDEX):
        self.num_classes = num_classes
        self.ignore_index = ignore_index
        self.matrix = torch.zeros(num_classes, num_classes, dtype=torch.int64)

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        """pred, target: integer label maps of the same shape."""
        keep = target != self.ignore_index
        target, pred = target[keep].long(), pred[keep].long()
        if (target >= self.num_classes).any() or (target < 0).any():
            raise ValueError(f"label outside 0..{self.num_classes - 1} (and not {self.ignore_index}) in target")
        index = target * self.num_classes + pred
        self.matrix += torch.bincount(index.cpu(), minlength=self.num_classes**2).reshape(self.num_classes, -1)

    def all_reduce(self) -> None:
        self.matrix = _all_reduce(self.matrix)

    def iou(self) -> list[float | None]:
        """Per-class TP / (TP + FP + FN); None for a class absent from both prediction and target."""
        tp = self.matrix.diag()
        union = self.matrix.sum(0) + self.matrix.sum(1) - tp
        return [float(t) / float(u) if u > 0 else None for t, u in zip(tp, union)]

    def compute(self, person_class: int = PERSON_CLASS) -> dict[str, float | None]:
        ious = self.iou()
        present = [v for v in ious if v is not None]
        return {"people_iou": ious[person_class], "miou": sum(present) / len(present) if present else None,
                "pixel_acc": float(self.matrix.diag().sum()) / max(1, int(self.matrix.sum()))}


class Evaluator:
    """Scores model outputs against ground truth with the paper's protocol.

    Predictions are upsampled (bilinear) to the ground truth's size, depth clamped to
    [0, max_depth_m], segmentation taken as the arg-max. Reports depth errors on all valid
    pixels, the same restricted to ground-truth person pixels (prefix `person_`), and IoUs.
    """

    def __init__(self, num_classes: int = 2, max_depth_m: float = MAX_DEPTH_M, person_class: int = PERSON_CLASS,
                 ignore_index: int = IGNORE_INDEX):
        self.max_depth_m = max_depth_m
        self.person_class = person_class
        self.depth = DepthMeter()
        self.person_depth = DepthMeter()
        self.confusion = ConfusionMatrix(num_classes, ignore_index)

    @torch.no_grad()
    def update(self, outputs: dict[str, torch.Tensor], depth_m: torch.Tensor, labels: torch.Tensor) -> None:
        """outputs: a model's dict; depth_m (B, 1, H, W) metres, 0 invalid; labels (B, H, W)."""
        outputs = upsample_outputs(outputs, tuple(depth_m.shape[-2:]))
        pred_m = outputs["depth"].float().clamp(0.0, self.max_depth_m)
        self.depth.update(pred_m, depth_m)
        self.person_depth.update(pred_m, depth_m, (labels == self.person_class)[:, None])
        self.confusion.update(outputs["seg"].argmax(1), labels)

    def all_reduce(self) -> None:
        for meter in (self.depth, self.person_depth, self.confusion):
            meter.all_reduce()

    def compute(self) -> dict[str, float | None]:
        results: dict[str, float | None] = dict(self.depth.compute())
        results.update({f"person_{k}": v for k, v in self.person_depth.compute().items()})
        results.update(self.confusion.compute(self.person_class))
        results["images"] = self.depth.images
        return results


def paired_median_difference(a: np.ndarray, b: np.ndarray, *, groups=None, resamples: int = 2000, seed: int = 0
                             ) -> tuple[float, float, float]:
    """median(a) - median(b) for paired samples (a[i], b[i]: one person scored by two models), and
    its 95 % bootstrap interval (people resampled with replacement, the pairs kept together).

    groups (N,): where samples are not independent (the frames of one clip show one scene), the
    bootstrap resamples whole groups instead of people (a cluster bootstrap).
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError(f"paired samples need two equal, non-empty 1-D arrays, got {a.shape} and {b.shape}")
    rng = np.random.default_rng(seed)
    if groups is None:
        picks = rng.integers(0, len(a), (resamples, len(a)))
        differences = np.median(a[picks], axis=1) - np.median(b[picks], axis=1)
    else:
        _, group = np.unique(np.asarray(groups), return_inverse=True)
        members = [np.flatnonzero(group == g) for g in range(group.max() + 1)]
        differences = np.empty(resamples)
        for i, chosen in enumerate(rng.integers(0, len(members), (resamples, len(members)))):
            rows = np.concatenate([members[g] for g in chosen])
            differences[i] = np.median(a[rows]) - np.median(b[rows])
    low, high = np.percentile(differences, [2.5, 97.5])
    return float(np.median(a) - np.median(b)), float(low), float(high)


def prediction_agreement(reference, results) -> tuple[float, float]:
    """How far reduced-precision predictions keep to the reference ones (`Predictor.predict` results of
    the same frames): (share of pixels whose depths agree within 1.25x, share of pixels with the same
    person label)."""
    ratio = np.concatenate([np.maximum(a.depth_m / np.maximum(b.depth_m, 1e-6),
                                       b.depth_m / np.maximum(a.depth_m, 1e-6)).ravel()
                            for a, b in zip(reference, results)])
    masks = np.mean([np.mean(a.person_mask == b.person_mask) for a, b in zip(reference, results)])
    return float(np.mean(ratio < 1.25)), float(masks)


def _all_reduce(tensor: torch.Tensor) -> torch.Tensor:
    if not (dist.is_available() and dist.is_initialized()):
        return tensor
    reduced = tensor.clone()
    if dist.get_backend() == "nccl":
        reduced = reduced.cuda()
    dist.all_reduce(reduced)
    return reduced.cpu()
