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

Scene scale against the person's own error: the person error left once each frame's prediction is
rescaled so that its background (or its floor: the background pixels the true floor plane of the
record's mounting explains to 1 %) reads right on median. If people were wrong because the network
misjudged the whole scene's scale, these errors would be small; then telling the network the scale
(e.g. the camera's mounting) would fix them. And the floor at the feet: for people whose lowest
row is inside the frame, the floor's log ratio in a band just below their feet, beside their own;
a network that stands people on its own floor reads both alike.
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
MIN_PIXELS = 20  # people (and floors) with fewer valid pixels are skipped
FEET_BAND_PX = (2, 6)  # rows below a person's lowest row where the floor at its feet is read (frame pixels)
FLOOR_TOLERANCE = 0.01  # background pixels whose true depth the true floor plane explains to this are floor
UPRIGHT = ("stand", "walk", "wave")  # the generator's activities whose box spans the person's height


def relative_error(log_ratios: np.ndarray) -> float:
    """Median |pred / true - 1| of log ratios."""
    return float(np.median(np.abs(np.expm1(log_ratios))))


def true_floor(record) -> GroundPlane | None:
    """The floor of a synthetic frame, from the camera's mounting in its record; None without one."""
    extra = record.extra
    if "camera_height_m" not in extra:
        return None
    return GroundPlane.from_mounting(extra["camera_height_m"], extra.get("camera_pitch_deg", 0.0))


def person_height_m(record, person) -> float | None:
    """The height (m) of an upright person whose box lies inside the frame, from the box and the
    camera's mounting; None for other people, or frames without a mounting."""
    x0, y0, x1, y1 = person.bbox
    activity = record.extra.get("activities", {}).get(str(person.id))
    plane = true_floor(record)
    if activity not in UPRIGHT or plane is None or x0 <= 0 or y0 <= 0 or x1 >= record.width or y1 >= record.height:
        return None
    foot_px = ((x0 + x1) / 2, y1 - 0.5)
    floor_m = plane.depth_at(*foot_px, record.intrinsics)
    one_metre = height_prior_distance(foot_px, y0 - 0.5, plane, record.intrinsics, height_m=1.0)
    return floor_m / one_metre if floor_m and one_metre else None


def floor_pixels(record, true_m: np.ndarray, background: np.ndarray) -> np.ndarray | None:
    """(H, W) bool: background pixels on the record's true floor plane; None without a mounting."""
    plane = true_floor(record)
    if plane is None:
        return None
    floor_m = plane.depth_map(record.intrinsics, true_m.shape)
    return background & (floor_m > 0) & (np.abs(true_m - floor_m) < FLOOR_TOLERANCE * floor_m)


def feet_floor_log_ratio(pixels: np.ndarray, floor: np.ndarray, log_ratio: np.ndarray) -> float:
    """Median log ratio of the floor in the band below a person's lowest row, within its lowest
    columns; NaN when the person reaches the bottom border or too little floor is there."""
    rows, columns = np.nonzero(pixels)
    bottom = rows.max()
    feet = columns[rows >= bottom - 2]
    band = np.zeros_like(floor)
    band[bottom + FEET_BAND_PX[0]:bottom + FEET_BAND_PX[1], feet.min():feet.max() + 1] = True
    band &= floor
    if bottom >= pixels.shape[0] - FEET_BAND_PX[1] or band.sum() < 3:
        return math.nan
    return float(np.median(log_ratio[band]))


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
        log_ratio = np.log(np.maximum(pred_m, 1e-3) / np.maximum(true_m, 1e-3))
        scene = np.median(log_ratio[background])
        floor = floor_pixels(record, true_m, background)
        floor = floor if floor is not None and floor.sum() >= MIN_PIXELS else None
        floor_scene = math.nan if floor is None else float(np.median(log_ratio[floor]))
        people = {p.id: p for p in record.people or ()}
        for person_id in np.unique(instance[(instance > 0) & (instance != 255)]):
            pixels = valid & (instance == person_id)
            if pixels.sum() >= MIN_PIXELS:
                true_distance = float(np.median(true_m[pixels]))
                interior = binary_erosion(pixels, iterations=edge_px)
                interior = interior if interior.sum() >= MIN_PIXELS else pixels
                height = person_height_m(record, people[person_id]) if person_id in people else None
                feet = math.nan if floor is None else feet_floor_log_ratio(pixels, floor, log_ratio)
                rows.append((float(np.log(np.median(pred_m[pixels]) / true_distance)), float(scene), true_distance,
                             float(np.log(np.median(pred_m[interior]) / true_distance)),
                             math.nan if height is None else height, record.extra.get("camera_height_m", math.nan),
                             floor_scene, feet))
    person, scene, distance, inner, heights, camera, floor_scene, feet = (np.array(column) for column in zip(*rows))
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
            "camera_height_correlation": _correlation(np.log(camera), inner),
            "scene_scale": scene_scale(person, scene, floor_scene, feet)}


def scene_scale(person: np.ndarray, scene: np.ndarray, floor_scene: np.ndarray, feet: np.ndarray) -> dict:
    """The person error once each frame's scale is set right by its background or its floor, and the
    floor's bias at the feet of the people who have one beside theirs."""
    on_floor, standing = np.isfinite(floor_scene), np.isfinite(feet)
    return {"person_error_background_rescaled": relative_error(person - scene),
            "people_with_floor": int(on_floor.sum()),
            "person_error_with_floor": relative_error(person[on_floor]),
            "person_error_floor_rescaled": relative_error(person[on_floor] - floor_scene[on_floor]),
            "floor_error": relative_error(floor_scene[on_floor]),
            "people_with_floor_at_feet": int(standing.sum()),
            "person_bias_with_floor_at_feet": float(np.median(person[standing])),
            "floor_at_feet_bias": float(np.median(feet[standing])),
            "floor_at_feet_error": relative_error(feet[standing])}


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
    scale = result["scene_scale"]
    print(f"  rescaled per frame: person error {scale['person_error_background_rescaled']:.1%} by the background; "
          f"{scale['person_error_with_floor']:.1%} -> {scale['person_error_floor_rescaled']:.1%} by the floor "
          f"({scale['people_with_floor']} people; the floor's own error {scale['floor_error']:.1%})")
    print(f"  {scale['people_with_floor_at_feet']} people with floor at their feet: person bias "
          f"{scale['person_bias_with_floor_at_feet']:+.3f} log, the floor there {scale['floor_at_feet_bias']:+.3f} "
          f"(error {scale['floor_at_feet_error']:.1%})")
    for name, row in result["by_true_distance"].items():
        print(f"  {name}: {row['people']} people, person error {row['person_error']:.1%} "
              f"(bias {row['person_bias']:+.3f}), interior {row['interior_error']:.1%} "
              f"(bias {row['interior_bias']:+.3f}), background {row['background_error']:.1%}")


if __name__ == "__main__":
    main()
