"""Training losses: smooth L1 (the paper's) or scale-invariant log (SILog) on valid depth, plus
cross-entropy on segmentation, and optionally a per-person distance term and a soft person IoU term."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from .data.format import IGNORE_LABEL, PERSON_CLASS
from .resample import resize_depth, resize_labels

IGNORE_INDEX = IGNORE_LABEL  # the label of unknown pixels, as the dataset format writes it


@dataclass(frozen=True)
class LossConfig:
    depth_weight: float = 1.0
    seg_weight: float = 1.0
    ignore_index: int = IGNORE_INDEX
    person_depth_weight: float = 0.0  # extra weight of person pixels in the depth loss (0 = the paper's)
    person_class: int = PERSON_CLASS
    depth_loss: str = "paper"  # "paper" (smooth L1, metres) or "silog"
    silog_lambda: float = 0.5
    person_distance_weight: float = 0.0  # weight of `person_distance_loss` (0 = off)
    seg_at_label_size: bool = False  # cross-entropy on logits upsampled to the labels (False: labels shrunk)
    person_iou_weight: float = 0.0  # weight of `soft_person_iou_loss` (0 = off)


def depth_loss(pred_m: torch.Tensor, target_m: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
    """Smooth L1 (beta 1) over pixels with target > 0; targets are resized to the prediction.

    pred_m (B, 1, h, w), target_m (B, 1, H, W) metres; weight (B, 1, h, w) per-pixel weights or
    None (a plain mean). Zero (with a gradient) if no pixel is valid.
    """
    target_m = resize_depth(target_m, tuple(pred_m.shape[-2:]))
    valid = target_m > 0
    if not valid.any():
        return pred_m.sum() * 0.0
    if weight is None:
        return F.smooth_l1_loss(pred_m[valid], target_m[valid])
    per_pixel = F.smooth_l1_loss(pred_m[valid], target_m[valid], reduction="none")
    return (per_pixel * weight[valid]).sum() / weight[valid].sum()


def silog_loss(pred_m: torch.Tensor, target_m: torch.Tensor, weight: torch.Tensor | None = None,
               lam: float = 0.5, min_depth_m: float = 1e-3) -> torch.Tensor:
    """Scale-invariant log loss sqrt(E[g^2] - lam E[g]^2), g = log pred - log target over pixels with
    target > 0 (Eigen et al. 2014; lam 0.5 as in BTS and AdaBins); shapes as `depth_loss`, weighted
    means when `weight` is given. Zero (with a gradient) if no pixel is valid."""
    target_m = resize_depth(target_m, tuple(pred_m.shape[-2:]))
    valid = target_m > 0
    if not valid.any():
        return pred_m.sum() * 0.0
    g = torch.log(pred_m[valid].clamp(min=min_depth_m)) - torch.log(target_m[valid])
    w = torch.ones_like(g) if weight is None else weight[valid]
    mean, mean_sq = (w * g).sum() / w.sum(), (w * g * g).sum() / w.sum()
    return torch.sqrt((mean_sq - lam * mean * mean).clamp(min=1e-12))


def person_distance_loss(pred_m: torch.Tensor, target_m: torch.Tensor, instance: torch.Tensor,
                         ignore_index: int = IGNORE_INDEX, min_depth_m: float = 1e-3) -> torch.Tensor:
    """Mean over the ground-truth people of |mean log pred - mean log target| over each person's
    pixels with target > 0: every person's distance counts once, whatever their size.

    pred_m (B, 1, h, w), target_m (B, 1, H, W) metres; instance (B, H, W) ids (0 background,
    `ignore_index` unknown), resized to (h, w). Zero (with a gradient) if no person has valid depth.
    """
    size = tuple(pred_m.shape[-2:])
    target = resize_depth(target_m, size)[:, 0]
    instance = resize_labels(instance, size)
    person = (target > 0) & (instance > 0) & (instance != ignore_index)
    if not person.any():
        return pred_m.sum() * 0.0
    image = torch.arange(len(instance), device=instance.device).view(-1, 1, 1).expand_as(instance)
    _, person_index = torch.unique((image * (ignore_index + 1) + instance)[person], return_inverse=True)
    log_ratio = torch.log(pred_m[:, 0][person].clamp(min=min_depth_m)) - torch.log(target[person])
    sums = torch.zeros(int(person_index.max()) + 1, device=pred_m.device).index_add(0, person_index, log_ratio)
    counts = torch.bincount(person_index).to(sums.dtype)
    return (sums / counts).abs().mean()


def seg_loss(logits: torch.Tensor, labels: torch.Tensor, ignore_index: int = IGNORE_INDEX) -> torch.Tensor:
    """Cross-entropy of logits (B, C, h, w) against labels (B, H, W) resized (nearest) to (h, w)."""
    labels = resize_labels(labels, tuple(logits.shape[-2:]))
    if not (labels != ignore_index).any():
        return logits.sum() * 0.0
    return F.cross_entropy(logits, labels.long(), ignore_index=ignore_index)


def soft_person_iou_loss(logits: torch.Tensor, labels: torch.Tensor, person_class: int = PERSON_CLASS,
                         ignore_index: int = IGNORE_INDEX) -> torch.Tensor:
    """1 - soft IoU of the person class over the batch's known pixels: sum(p y) / sum(p + y - p y), with
    p the softmax person probability of logits (B, C, h, w) and y the person indicator of labels
    (B, h, w) (same size). Pooled over the batch, as People IoU is over a set. Zero (with a gradient)
    if the batch has no person pixel and no known pixel predicted person."""
    known = labels != ignore_index
    prob = torch.softmax(logits, dim=1)[:, person_class][known]
    truth = (labels[known] == person_class).to(prob.dtype)
    intersection = (prob * truth).sum()
    union = (prob + truth).sum() - intersection
    return 1.0 - intersection / union if union > 1e-6 else logits.sum() * 0.0


def total_loss(
    outputs: dict[str, torch.Tensor],
    depth_m: torch.Tensor,
    labels: torch.Tensor,
    config: LossConfig = LossConfig(),
    instance: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """{"loss", "depth", "seg"} for a model's outputs against depth (B, 1, H, W) m and labels (B, H, W);
    plus "person_distance" when `config.person_distance_weight` is set, which needs instance (B, H, W),
    and "person_iou" when `config.person_iou_weight` is set."""
    weight = None
    if config.person_depth_weight:
        person = resize_labels(labels, tuple(outputs["depth"].shape[-2:])) == config.person_class
        weight = 1.0 + config.person_depth_weight * person[:, None].float()
    if config.depth_loss == "silog":
        depth = silog_loss(outputs["depth"], depth_m, weight, config.silog_lambda)
    elif config.depth_loss == "paper":
        depth = depth_loss(outputs["depth"], depth_m, weight)
    else:
        raise ValueError(f"unknown depth loss {config.depth_loss!r}; choose paper or silog")
    logits = outputs["seg"]
    if config.seg_at_label_size and tuple(logits.shape[-2:]) != tuple(labels.shape[-2:]):
        # bilinear, as evaluation and `hdes run` bring the output to the frame
        logits = F.interpolate(logits, size=tuple(labels.shape[-2:]), mode="bilinear", align_corners=False)
    labels = resize_labels(labels, tuple(logits.shape[-2:]))  # once, for both segmentation terms
    seg = seg_loss(logits, labels, config.ignore_index)
    losses = {"loss": config.depth_weight * depth + config.seg_weight * seg, "depth": depth, "seg": seg}
    if config.person_iou_weight:
        losses["person_iou"] = soft_person_iou_loss(logits, labels, config.person_class, config.ignore_index)
        losses["loss"] = losses["loss"] + config.person_iou_weight * losses["person_iou"]
    if config.person_distance_weight:
        if instance is None:
            raise ValueError("the person distance loss needs the instance map")
        losses["person_distance"] = person_distance_loss(outputs["depth"], depth_m, instance, config.ignore_index)
        losses["loss"] = losses["loss"] + config.person_distance_weight * losses["person_distance"]
    return losses
