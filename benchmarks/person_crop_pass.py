"""Can the network read a person better from a closer look? The person-crop pass, measured.

    python benchmarks/person_crop_pass.py --weights A.safetensors [B.pt ...]
        [--data runs/selection1600-cad60-8103-who] [--frames 400] [--ratio 0.5] [--json out.json]

For every ground-truth person of a rendered set, each model's person distance is read twice, as
the model card reads it (the median predicted depth over the person's true pixels with valid
ground truth, against the median true depth there):
- "frame": from the whole frame, as `hdes run` sees it;
- "crop": from a window `ratio` times the frame's height and width, centred on the person's box
  and moved inside the frame, given to the Predictor as a frame of its own with the window's
  intrinsics (so at 1 / ratio times the resolution of the whole-frame pass at the network's input),
  over the person's pixels inside the window.
Reported per model: the median relative error of both, of their geometric mean ("both", with the
95 % bootstrap interval of its difference from "frame", people resampled), and the same for the
people wholly inside their window, and by true distance. A crop pass pays where
"crop" or "both" is below "frame".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.ndimage import find_objects
from tqdm import tqdm

from hdes.data.format import Intrinsics, frame_paths, read_depth_m, read_index, read_mask, read_rgb, write_text
from hdes.deploy.predictor import Predictor

DISTANCE_BINS_M = (0.0, 2.0, 3.0, 4.0, 6.0, 20.0)


def crop_window(box: tuple[slice, slice], frame_hw: tuple[int, int], ratio: float
                ) -> tuple[int, int, int, int]:
    """(top, left, height, width) of the window `ratio` times the frame, centred on box, inside the frame."""
    height, width = max(1, round(frame_hw[0] * ratio)), max(1, round(frame_hw[1] * ratio))
    centre_y, centre_x = (box[0].start + box[0].stop) / 2, (box[1].start + box[1].stop) / 2
    top = int(min(max(0, round(centre_y - height / 2)), frame_hw[0] - height))
    left = int(min(max(0, round(centre_x - width / 2)), frame_hw[1] - width))
    return top, left, height, width


def person_log_ratios(predictor: Predictor, root: Path, frames: int, ratio: float) -> list[dict]:
    """One dict per ground-truth person of the first `frames` frames at root: true distance (m),
    log(pred / true) from the whole frame and from its window, and whether it lies wholly inside."""
    people = []
    for record in tqdm(read_index(root)[:frames], desc=f"{root.name}", unit="frame", leave=False):
        paths = frame_paths(root, record.frame)
        rgb, depth, instance = read_rgb(paths["rgb"]), read_depth_m(paths["depth"]), read_mask(paths["mask"])
        k = record.intrinsics
        whole = predictor.predict(rgb, intrinsics=k, full_resolution=True).depth_m
        for index, box in enumerate(find_objects(instance), start=1):
            if box is None or index == 255:
                continue
            pixels = (instance == index) & (depth > 0)
            if not pixels.any():
                continue
            top, left, h, w = crop_window(box, instance.shape, ratio)
            window = (slice(top, top + h), slice(left, left + w))
            inside = pixels[window]
            if not inside.any():
                continue
            crop_k = Intrinsics(k.fx, k.fy, k.cx - left, k.cy - top)
            crop = predictor.predict(np.ascontiguousarray(rgb[window]), intrinsics=crop_k, full_resolution=True).depth_m
            truth = float(np.median(depth[pixels]))
            people.append({
                "distance_m": truth,
                "frame": float(np.log(np.median(whole[pixels]) / truth)),
                "crop": float(np.log(np.median(crop[inside]) / np.median(depth[window][inside]))),
                "wholly_inside": bool(inside.sum() == pixels.sum()),
            })
    return people


def relative_error(log_ratios: np.ndarray) -> float:
    """Median |pred / true - 1| of log ratios."""
    return round(float(np.median(np.abs(np.expm1(log_ratios)))), 4)


def summary(people: list[dict]) -> dict:
    """Median |relative error| of the frame, crop and both (geometric mean) readings."""
    if not people:
        return {"people": 0}
    frame, crop = np.array([p["frame"] for p in people]), np.array([p["crop"] for p in people])
    both = (frame + crop) / 2
    return {"people": len(people), "frame": relative_error(frame), "crop": relative_error(crop),
            "both": relative_error(both), "both_minus_frame_95": paired_interval(frame, both),
            "crop_bias": round(float(np.expm1(np.median(crop))), 4)}


def paired_interval(before: np.ndarray, after: np.ndarray, resamples: int = 2000) -> list[float]:
    """95 % bootstrap interval of relative_error(after) - relative_error(before), people resampled."""
    rng = np.random.default_rng(0)
    picks = rng.integers(0, len(before), (resamples, len(before)))
    differences = [relative_error(after[pick]) - relative_error(before[pick]) for pick in picks]
    return [round(float(q), 4) for q in np.percentile(differences, [2.5, 97.5])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", type=Path, nargs="+", required=True, help="model files (any Predictor backend)")
    parser.add_argument("--data", type=Path, default=Path("runs/selection1600-cad60-8103-who"))
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--ratio", type=float, default=0.5, help="the window's side over the frame's (0, 1]")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if not 0 < args.ratio <= 1:
        parser.error(f"--ratio {args.ratio}: give a share of the frame's side in (0, 1]")
    results = {"data": str(args.data), "frames": args.frames, "ratio": args.ratio, "models": {}}
    for weights in args.weights:
        people = person_log_ratios(Predictor(weights), args.data, args.frames, args.ratio)
        bins = {f"{lo:g}-{hi:g} m": summary([p for p in people if lo <= p["distance_m"] < hi])
                for lo, hi in zip(DISTANCE_BINS_M, DISTANCE_BINS_M[1:])}
        results["models"][str(weights)] = {"all": summary(people),
                                           "wholly_inside": summary([p for p in people if p["wholly_inside"]]),
                                           **bins}
    print(json.dumps(results, indent=2))
    if args.json:
        write_text(args.json, json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
