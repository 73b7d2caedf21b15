"""How much People IoU a network's output resolution allows: the ground-truth masks themselves,
brought down to a coarser grid and back.

    python benchmarks/mask_resolution_cap.py [--data runs/selection-cad60-scenes runs/selection-epfl-scenes]
                                             [--input-hw 120x160] [--strides 1 2 4 8] [--frames 200]
                                             [--out docs/mask_resolution_cap.json]

For every frame, the true person mask (1 on person pixels, unknown pixels left out) is area-averaged to the grid of a
network run at --input-hw with output stride s (the person share of each cell), upsampled
bilinearly to the frame and thresholded at 0.5, as evaluation treats the network's probabilities;
People IoU is pooled over all frames. It estimates what a network whose logits live on that
grid can reach: an estimate, not a strict bound (logits steeper than shares place edges a little
better). HDES-Net's segmentation logits are at stride 4 of its input and are upsampled 2x inside
the network.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from hdes.data.format import IGNORE_LABEL, frame_paths, read_index, read_mask, write_text
from hdes.models.summary import parse_size


def resolution_cap(data: Path, input_hw: tuple[int, int], strides: list[int], frames: int) -> dict[int, float]:
    """stride -> pooled People IoU of the dataset's first `frames` masks through that grid."""
    intersection, union = dict.fromkeys(strides, 0), dict.fromkeys(strides, 0)
    for record in read_index(data)[:frames]:
        instances = read_mask(frame_paths(data, record.frame)["mask"])  # 0 background, k person k
        known = instances != IGNORE_LABEL
        person = ((instances > 0) & known).astype(np.float32)
        truth = person > 0.5
        h, w = person.shape
        for stride in strides:
            grid = (max(1, input_hw[1] // stride), max(1, input_hw[0] // stride))
            share = cv2.resize(person, grid, interpolation=cv2.INTER_AREA)
            back = cv2.resize(share, (w, h), interpolation=cv2.INTER_LINEAR) > 0.5
            intersection[stride] += int((back & truth & known).sum())
            union[stride] += int(((back | truth) & known).sum())
    return {stride: intersection[stride] / max(union[stride], 1) for stride in strides}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, nargs="+",
                        default=[Path("runs/selection-cad60-scenes"), Path("runs/selection-epfl-scenes")])
    parser.add_argument("--input-hw", default="120x160", help="the network's input, HxW (default: %(default)s)")
    parser.add_argument("--strides", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    input_hw = parse_size(args.input_hw)
    results = {"input_hw": list(input_hw), "frames": args.frames, "people_iou_cap": {}}
    for data in args.data:
        caps = resolution_cap(data, input_hw, args.strides, args.frames)
        results["people_iou_cap"][data.name] = {str(s): round(v, 4) for s, v in caps.items()}
        print(f"{data.name}: " + ", ".join(f"stride {s}: {100 * v:.1f} %" for s, v in caps.items()), flush=True)
    if args.out:
        write_text(args.out, json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
