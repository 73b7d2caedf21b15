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

The people's heights: for each person standing, walking or waving with its box inside the frame,
its height (m) follows from the box and the camera's mounting in the frame's record (the true
floor distance of its lowest row over the distance at which a 1 m person would span the box,
`hdes.perception.geometry.height_prior_distance`). Reported: their spread, and how much of the
network's error in the person's own depth (the interior's log ratio) the height explains (the
least-squares slope of that log ratio on the log of the height over the median height, and the
error left once that part is taken out): a network that judges distance by apparent size reads
tall people near and short people far. Also: the correlation of that log ratio with the log of the
camera's height above the floor (a camera higher than the network guesses makes people read near).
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
from hdes.perception.geometry import GroundPlane, height_prior_distance

DISTANCE_BINS_M = (0.0, 2.0, 3.0, 4.0, 6.0, 20.0)
MIN_PIXELS = 20  # people with fewer valid pixels are skipped
UPRIGHT = ("stand", "walk", "wave")  # the generator's activities whose box spans the person's height


def relative_error(log_ratios: np.ndarray) -> float:
    """Median |pred / true - 1| of log ratios."""
    return float(np.median(np.abs(np.expm1(log_ratios))))


def person_height_m(record, person) -> float | None:
    """The height (m) of an upright person whose box lies inside the frame, from the box and the
    camera's mounting; None for other people, or frames without a mounting."""
    x0, y0, x1, y1 = person.bbox
    extra = record.extra
    activity = extra.get("activities", {}).get(str(person.id))
    if (activity not in UPRIGHT or "camera_height_m" not in extra
            or x0 <= 0 or y0 <= 0 or x1 >= record.width or y1 >= record.height):
        return None
    plane = GroundPlane.from_mounting(extra["camera_height_m"], extra.get("camera_pitch_deg", 0.0))
    foot_px = ((x0 + x1) / 2, y1 - 0.5)
    floor_m = plane.depth_at(*foot_px, record.intrinsics)
    one_metre = height_prior_distance(foot_px, y0 - 0.5, plane, record.intrinsics, height_m=1.0)
    return floor_m / one_metre if floor_m and one_metre else None


def height_share(person: np.ndarray, heights: np.ndarray) -> dict:
    """How much of the people's (interior) log ratios their heights explain (NaN heights left out)."""
    known = np.isfinite(heights)
    log_height = np.log(heights[known] / np.median(heights[known]))
    slope, _ = np.polyfit(log_height, person[known], 1)
    return {"people": int(known.sum()), "median_m": float(np.median(heights[known])),
            "p5_p95_m": [float(v) for v in np.percentile(heights[known], [5, 95])],
            "median_abs_deviation": relative_error(log_height),
            "slope": float(slope), "correlation": float(np.corrcoef(log_height, person[known])[0, 1]),
            "person_error": relative_error(person[known]),
            "error_without_height_part": relative_error(person[known] - slope * log_height)}


def measure(predictor: Predictor, data: Path, frames: int) -> dict:
    """Per-person (log ratio, background log ratio, true distance m, interior log ratio, height m
    or NaN) over the first `frames` frames, summarised."""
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
        people = {p.id: p for p in record.people or ()}
        for person_id in np.unique(instance[(instance > 0) & (instance != 255)]):
            pixels = valid & (instance == person_id)
            if pixels.sum() >= MIN_PIXELS:
                true_distance = float(np.median(true_m[pixels]))
                interior = binary_erosion(pixels, iterations=edge_px)
                interior = interior if interior.sum() >= MIN_PIXELS else pixels
                height = person_height_m(record, people[person_id]) if person_id in people else None
                rows.append((float(np.log(np.median(pred_m[pixels]) / true_distance)), float(scene), true_distance,
                             float(np.log(np.median(pred_m[interior]) / true_distance)),
                             math.nan if height is None else height, record.extra.get("camera_height_m", math.nan)))
    person, scene, distance, inner, heights, camera = (np.array(column) for column in zip(*rows))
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
            "interior_bias": float(np.median(inner)), "by_true_distance": by_distance,
            "heights": height_share(inner, heights) if np.isfinite(heights).sum() >= 10 else None,
            "camera_height_correlation": _correlation(np.log(camera), inner)}


def _correlation(x: np.ndarray, y: np.ndarray) -> float | None:
    """Pearson correlation over the finite x (None with fewer than 10)."""
    known = np.isfinite(x)
    return float(np.corrcoef(x[known], y[known])[0, 1]) if known.sum() >= 10 else None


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
    if result["heights"]:
        h = result["heights"]
        print(f"  {h['people']} upright people in view: heights {h['p5_p95_m'][0]:.2f}-{h['p5_p95_m'][1]:.2f} m (p5-p95), "
              f"median deviation {h['median_abs_deviation']:.1%}; log ratio vs log height: slope {h['slope']:+.2f}, "
              f"correlation {h['correlation']:+.2f}; their interior error {h['person_error']:.1%}, "
              f"{h['error_without_height_part']:.1%} without the part their height explains")
    if result["camera_height_correlation"] is not None:
        print(f"  correlation of the interior log ratio with the log camera height: {result['camera_height_correlation']:+.2f}")
    for name, row in result["by_true_distance"].items():
        print(f"  {name}: {row['people']} people, person error {row['person_error']:.1%} "
              f"(bias {row['person_bias']:+.3f}), interior {row['interior_error']:.1%} "
              f"(bias {row['interior_bias']:+.3f}), background {row['background_error']:.1%}")


if __name__ == "__main__":
    main()
