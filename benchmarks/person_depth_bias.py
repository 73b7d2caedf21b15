"""Where the person distance error comes from: each person's depth against the scene behind them.

    python benchmarks/person_depth_bias.py [--weights PATH] [--data runs/selection-cad60-scenes]
                                           [--frames 200] [--out docs/person_depth_bias.json]

For every ground-truth person of a dataset (default: the CAD-60-like selection set of
`scripts/publish_weights.py`, seed 8000, which the model card's test sets never share), the
Predictor (the frame's intrinsics given) is scored on the log ratio of the median predicted to
the median true depth over the person's pixels, and on the same ratio over the frame's
background pixels. Reported: median |relative error| of both, the person's bias (median log
ratio; positive = predicted too far), and both by true distance. A person error far above the
background error, with a positive bias, means the network pulls people towards the depth of
the scene behind them. The same ratio over the person's interior (pixels more than one network
output pixel from the person's edge; all its pixels where fewer than 20 are left) separates the
depth blurred across the person's outline from an error in the person's own depth.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion
from tqdm import tqdm

from hdes.data.format import frame_paths, read_depth_m, read_index, read_mask, read_rgb, write_text
from hdes.deploy.predictor import Predictor, default_model_path

DISTANCE_BINS_M = (0.0, 2.0, 3.0, 4.0, 6.0, 20.0)
MIN_PIXELS = 20  # people with fewer valid pixels are skipped


def relative_error(log_ratios: np.ndarray) -> float:
    """Median |pred / true - 1| of log ratios."""
    return float(np.median(np.abs(np.expm1(log_ratios))))


def measure(predictor: Predictor, data: Path, frames: int) -> dict:
    """Per-person (log ratio, background log ratio, true distance m, interior log ratio) over the
    first `frames` frames, summarised."""
    rows = []
    for record in tqdm(read_index(data)[:frames], unit="frame", desc=data.name):
        paths = frame_paths(data, record.frame)
        true_m, instance = read_depth_m(paths["depth"]), read_mask(paths["mask"])
        prediction = predictor.predict(read_rgb(paths["rgb"]), intrinsics=record.intrinsics)
        edge_px = math.ceil(true_m.shape[1] / prediction.depth_m.shape[1])  # one output pixel, in frame pixels
        pred_m = prediction.to_frame().depth_m
        valid = true_m > 0
        background = valid & (instance == 0)
        if background.sum() < MIN_PIXELS:
            continue
        scene = np.median(np.log(np.maximum(pred_m[background], 1e-3) / true_m[background]))
        for person_id in np.unique(instance[(instance > 0) & (instance != 255)]):
            pixels = valid & (instance == person_id)
            if pixels.sum() >= MIN_PIXELS:
                true_distance = float(np.median(true_m[pixels]))
                interior = binary_erosion(pixels, iterations=edge_px)
                interior = interior if interior.sum() >= MIN_PIXELS else pixels
                rows.append((float(np.log(np.median(pred_m[pixels]) / true_distance)), float(scene), true_distance,
                             float(np.log(np.median(pred_m[interior]) / true_distance))))
    person, scene, distance, inner = (np.array(column) for column in zip(*rows))
    by_distance = {}
    for low, high in zip(DISTANCE_BINS_M[:-1], DISTANCE_BINS_M[1:]):
        inside = (distance >= low) & (distance < high)
        if inside.any():
            by_distance[f"{low:g}-{high:g} m"] = {
                "people": int(inside.sum()), "person_error": relative_error(person[inside]),
                "person_bias": float(np.median(person[inside])), "background_error": relative_error(scene[inside]),
                "interior_error": relative_error(inner[inside]), "interior_bias": float(np.median(inner[inside]))}
    return {"people": len(rows), "person_error": relative_error(person), "person_bias": float(np.median(person)),
            "background_error": relative_error(scene), "interior_error": relative_error(inner),
            "interior_bias": float(np.median(inner)), "by_true_distance": by_distance}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", type=Path, default=default_model_path())
    parser.add_argument("--data", type=Path, default=Path("runs/selection-cad60-scenes"))
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("docs/person_depth_bias.json"))
    args = parser.parse_args()
    result = {"weights": str(args.weights), "data": str(args.data),
              **measure(Predictor(args.weights, threads=args.threads), args.data, args.frames)}
    write_text(args.out, json.dumps(result, indent=2) + "\n")
    print(f"{result['people']} people: person error {result['person_error']:.1%} (bias {result['person_bias']:+.3f} "
          f"log), interior {result['interior_error']:.1%} (bias {result['interior_bias']:+.3f}), "
          f"background error {result['background_error']:.1%}")
    for name, row in result["by_true_distance"].items():
        print(f"  {name}: {row['people']} people, person error {row['person_error']:.1%} "
              f"(bias {row['person_bias']:+.3f}), interior {row['interior_error']:.1%} "
              f"(bias {row['interior_bias']:+.3f}), background {row['background_error']:.1%}")


if __name__ == "__main__":
    main()
