"""`hdes data label`: person pseudo-labels from torchvision's Mask R-CNN (the paper's recipe).

Weights come from `--weights PATH` or the torch hub cache (they are never downloaded here).
Each detection of the COCO person class above the score threshold becomes one instance id
(1 = most confident); where masks overlap the more confident one wins.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from .format import (DatasetError, FrameRecord, frame_paths, read_depth_m, read_index, read_rgb, write_index,
                     write_png, write_text)
from .people import measure_people

COCO_PERSON = 1
WEIGHTS_FILE = "maskrcnn_resnet50_fpn_coco-bf2d0c1e.pth"
MAX_INSTANCES = 254


@dataclass(frozen=True)
class LabelConfig:
    score_threshold: float = 0.5
    mask_threshold: float = 0.5
    min_size: int = 800  # Mask R-CNN's internal resize of the shorter side
    device: str = "cpu"


def find_weights(weights: Path | None) -> Path:
    if weights is not None:
        if not Path(weights).is_file():
            raise FileNotFoundError(f"{weights}: no such weights file")
        return Path(weights)
    cached = Path(torch.hub.get_dir()) / "checkpoints" / WEIGHTS_FILE
    if cached.is_file():
        return cached
    raise FileNotFoundError(f"no Mask R-CNN weights: pass --weights PATH or put {WEIGHTS_FILE} (torchvision's "
                            f"COCO maskrcnn_resnet50_fpn) in {cached.parent}")


def load_maskrcnn(weights: Path, config: LabelConfig) -> torch.nn.Module:
    from torchvision.models.detection import maskrcnn_resnet50_fpn

    model = maskrcnn_resnet50_fpn(weights=None, weights_backbone=None, num_classes=91,
                                  min_size=config.min_size, max_size=max(1333, 2 * config.min_size))
    state = torch.load(weights, map_location="cpu", weights_only=True)
    try:
        model.load_state_dict(state.get("model", state) if isinstance(state, dict) else state)
    except (RuntimeError, AttributeError) as error:
        raise DatasetError(f"{weights}: not torchvision maskrcnn_resnet50_fpn COCO weights "
                           f"({str(error).splitlines()[0]})") from None
    return model.eval().to(config.device)


@torch.no_grad()
def person_instances(model: torch.nn.Module, rgb: np.ndarray, config: LabelConfig) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W) uint8 instance mask: 0 background, k = k-th most confident person."""
    image = torch.from_numpy(rgb).permute(2, 0, 1).float().div(255).to(config.device)
    detections = model([image])[0]
    keep = (detections["labels"] == COCO_PERSON) & (detections["scores"] >= config.score_threshold)
    order = torch.argsort(detections["scores"][keep], descending=True)[:MAX_INSTANCES]
    masks = (detections["masks"][keep][order, 0] > config.mask_threshold).cpu().numpy()
    instance = np.zeros(rgb.shape[:2], np.uint8)
    for k in range(len(masks) - 1, -1, -1):  # least confident first, so the most confident wins overlaps
        instance[masks[k]] = k + 1
    return instance


def label_dataset(root: Path, weights: Path | None = None, config: LabelConfig = LabelConfig(),
                  progress: bool = True) -> int:
    """Write Mask R-CNN person masks and per-person records for every frame; returns frames labelled."""
    root = Path(root)
    records = read_index(root)
    model = load_maskrcnn(find_weights(weights), config)
    labelled = []
    for record in tqdm(records, desc="labelling", unit="frame", disable=None if progress else True):
        paths = frame_paths(root, record.frame)
        instance = person_instances(model, read_rgb(paths["rgb"]), config)
        people = measure_people(read_depth_m(paths["depth"]), instance, record.intrinsics)
        labelled.append(FrameRecord(record.frame, record.sequence, record.width, record.height, record.intrinsics,
                                    people, {**record.extra, "masks": "maskrcnn"}))
        write_png(paths["mask"], instance)
        write_text(paths["record"], labelled[-1].to_json())
    write_index(root, labelled)
    return len(labelled)
