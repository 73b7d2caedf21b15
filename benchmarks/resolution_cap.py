"""How much a network's output resolution allows: the ground truth itself brought down to a coarser
grid and back, scored as `hdes eval` scores a prediction.

    python benchmarks/resolution_cap.py [--data runs/fresh_scenes/cad60 runs/fresh_scenes/epfl
                                                runs/paper_protocol_stage18/cad60-5rooms:test]
                                        [--input-hw 120x160 240x320] [--strides 2 4 8] [--frames 200]
                                        [--out docs/resolution_cap.json]

A set is a dataset folder, optionally with `:split` (default: every frame). As in evaluation, each
frame's labels are brought to each --input-hw first (nearest neighbour). Then, for each output stride s:
- depth: the valid depth pixels are averaged over each cell of the stride-s grid (holes left out),
  upsampled bilinearly and scored on the valid pixels: RMSE (metres) and delta1, per image and then
  averaged over images, as `hdes eval` does;
- person mask: the person share of each cell, upsampled bilinearly and thresholded at 0.5, as
  evaluation treats probabilities; People IoU pooled over all frames, unknown pixels left out.
These estimate what a network whose outputs live on that grid can reach: estimates, not strict
bounds (a network can place an edge inside a cell a little better than the cell's average does).
HDES-Net computes depth and segmentation logits at stride 4 of its input and upsamples them 2x
inside the network (`refine=true` adds a stride-2 residual to the segmentation only).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import torch

from hdes.data.format import IGNORE_LABEL, frame_paths, read_depth_m, read_index, read_mask, read_split, write_text
from hdes.metrics import depth_errors
from hdes.models.summary import parse_size


def through_grid(values: np.ndarray, weights: np.ndarray, stride: int) -> np.ndarray:
    """(H, W) float values averaged with (H, W) weights over the stride grid, upsampled back bilinearly."""
    h, w = values.shape
    grid = (max(1, w // stride), max(1, h // stride))
    total = cv2.resize(values * weights, grid, interpolation=cv2.INTER_AREA)
    weight = cv2.resize(weights, grid, interpolation=cv2.INTER_AREA)
    cells = np.where(weight > 0, total / np.maximum(weight, 1e-9), 0.0).astype(np.float32)
    return cv2.resize(cells, (w, h), interpolation=cv2.INTER_LINEAR)


def resolution_cap(data: Path, split: str | None, input_hw: tuple[int, int], strides: list[int],
                   frames: int) -> dict[str, dict[str, float]]:
    """stride -> {rmse (m), delta1, people_iou} of the set's first `frames` frames (HxW input_hw) through that grid."""
    names = read_split(data, split) if split else [record.frame for record in read_index(data)]
    size = (input_hw[1], input_hw[0])
    squared, delta1 = {s: [] for s in strides}, {s: [] for s in strides}
    intersection, union = dict.fromkeys(strides, 0), dict.fromkeys(strides, 0)
    for frame in names[:frames]:
        paths = frame_paths(data, frame)
        depth = cv2.resize(read_depth_m(paths["depth"]).astype(np.float32), size, interpolation=cv2.INTER_NEAREST)
        instances = cv2.resize(read_mask(paths["mask"]), size, interpolation=cv2.INTER_NEAREST)
        valid = depth > 0
        known = instances != IGNORE_LABEL
        person = (instances > 0) & known
        for stride in strides:
            if valid.any():
                back = through_grid(depth, valid.astype(np.float32), stride)[valid]
                errors = depth_errors(torch.from_numpy(back), torch.from_numpy(depth[valid]))
                squared[stride].append(float(errors["mse"]))
                delta1[stride].append(float(errors["delta1"]))
            mask = through_grid(person.astype(np.float32), known.astype(np.float32), stride) > 0.5
            intersection[stride] += int((mask & person & known).sum())
            union[stride] += int(((mask | person) & known).sum())
    return {str(s): {"rmse": round(float(np.sqrt(np.mean(squared[s]))), 4), "delta1": round(float(np.mean(delta1[s])), 4),
                     "people_iou": round(intersection[s] / max(union[s], 1), 4)} for s in strides}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", nargs="+", default=["runs/fresh_scenes/cad60", "runs/fresh_scenes/epfl",
                                                      "runs/paper_protocol_stage18/cad60-5rooms:test"])
    parser.add_argument("--input-hw", nargs="+", default=["120x160", "240x320"],
                        help="the network's inputs, HxW (default: %(default)s; 120x160 is the shipped model's)")
    parser.add_argument("--strides", type=int, nargs="+", default=[2, 4, 8])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    results = {"frames": args.frames, "sets": {}}
    for spec in args.data:
        folder, _, split = spec.partition(":")
        data = Path(folder)
        if not (data / "index.jsonl").is_file():
            raise SystemExit(f"resolution_cap: {data} is not a dataset (no index.jsonl); render it or pass another --data")
        for size in args.input_hw:
            caps = resolution_cap(data, split or None, parse_size(size), args.strides, args.frames)
            results["sets"].setdefault(spec, {})[size] = caps
            for stride, cap in caps.items():
                print(f"{spec} at {size}, stride {stride}: RMSE {cap['rmse']:.3f} m, delta1 {100 * cap['delta1']:.1f} %, "
                      f"People IoU {100 * cap['people_iou']:.1f} %", flush=True)
    if args.out:
        write_text(args.out, json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
