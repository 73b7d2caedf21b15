"""How well the ground-plane distance could do with a perfect network: the foot point taken from
each person's exact mask, the floor from the camera's exact mounting, scored against the person's
true distance (the median depth of its visible pixels), as `hdes run` measures it
(`hdes.perception.people.foot_point`, `hdes.perception.geometry.depth_below_foot` and
`foot_distance`; the floor just below the foot read from the exact depth). So what is left is the
source's own error: how far the foot contact lies from the median of the visible body (a stride, a
sitting person's feet, the body's thickness and turn), not the network's.

    python benchmarks/ground_plane_floor.py --data runs/tracking_clips/random-92*-who [--json out.json]

Measured at the frame's size and at the model's output size (the exact mask area-resampled and
thresholded at one half, as the network's mask is), over the people whose box does not reach the
image's bottom edge, overall and by activity. Per group: the median relative error (the bias the
fusion calibration divides out), the median |relative error|, and the median |relative error -
bias|, what is left after that calibration.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
from scipy.ndimage import find_objects

from hdes.data.format import frame_paths, read_depth_m, read_index, read_mask, write_text
from hdes.perception.geometry import GroundPlane, cut_by_bottom_edge, depth_below_foot, foot_distance
from hdes.perception.people import foot_point

MODEL_HW = (120, 160)  # the shipped model's output size (rows, columns)


def person_errors(root: Path, model_hw: tuple[int, int] = MODEL_HW) -> dict[str, list[tuple[str, float]]]:
    """resolution ("frame", "model") -> (activity, relative error) of each person with the feet in
    view in the rendered set at root (records with people and the camera's mounting)."""
    errors = defaultdict(list)
    for record in read_index(root):
        paths = frame_paths(root, record.frame)
        mask, depth = read_mask(paths["mask"]), read_depth_m(paths["depth"])
        plane = GroundPlane.from_mounting(record.extra["camera_height_m"], record.extra["camera_pitch_deg"])
        frame_hw = mask.shape
        for person in record.people or ():
            if cut_by_bottom_edge(person.bbox, frame_hw[0]):
                continue
            exact = mask == person.id
            small = cv2.resize(exact.astype(np.float32), model_hw[::-1], interpolation=cv2.INTER_AREA) > 0.5
            for resolution, person_mask in (("frame", exact), ("model", small)):
                instance = person_mask.astype(np.int32)
                box = find_objects(instance)
                if not box:
                    continue
                sy, sx = frame_hw[0] / instance.shape[0], frame_hw[1] / instance.shape[1]
                foot = foot_point(instance, 1, box[0], sx, sy)
                z = foot_distance(foot, person.bbox, plane, record.intrinsics, frame_hw,
                                  depth_below_foot(depth, foot, frame_hw))
                if z is not None:
                    activity = record.extra.get("activities", {}).get(str(person.id), "unknown")
                    errors[resolution].append((activity, z / person.distance_m - 1))
    return errors


def summary(errors: list[float]) -> dict:
    e = np.asarray(errors)
    bias = float(np.median(e))
    return {"people": len(e), "median_rel_bias": round(bias, 4), "median_abs_rel": round(float(np.median(np.abs(e))), 4),
            "median_abs_rel_after_bias": round(float(np.median(np.abs(e - bias))), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, nargs="+", required=True, help="rendered sets (hdes data synth)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    errors = defaultdict(list)
    for root in args.data:
        for resolution, values in person_errors(root).items():
            errors[resolution] += values
    results = {"data": [str(p) for p in args.data], "model_hw": list(MODEL_HW)}
    for resolution, values in errors.items():
        by_activity = defaultdict(list)
        for activity, error in values:
            by_activity[activity].append(error)
        results[resolution] = {"all": summary([e for _, e in values]),
                               **{a: summary(v) for a, v in sorted(by_activity.items())}}
    print(json.dumps(results, indent=2))
    if args.json:
        write_text(args.json, json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
