"""Which per-person distance `hdes run` should report, scored against exact ground truth: the
network's median depth over each person's mask at the model's output size (the speed path) or at
the frame's size (the prediction upsampled bilinearly, the old path), each with the whole mask or
without a band along the outline (`PeopleConfig.edge_band`), where depth blends into the background.

    python benchmarks/person_statistic.py [--model W] [--clips 6] [--frames 60] [--first-seed 9300]
                                          [--input-size 240x320] [--clips-dir runs/tracking_clips]

The defaults are the development clips of benchmarks/tracking_fusion.py (approach scenario,
CAD-60-like, seeds 9300+, never used for training or for the reported tables). Each frame's people
are matched to the true ones by box IoU (Hungarian, IoU >= 0.3); a true person's distance is the
median of its exact depth over its visible pixels. Reports, per statistic, the median |relative
error|, the median relative error (bias), the robust spread about it (what is left once the fusion
calibration divides the bias out) and how far the two paths part for the same statistic.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment
from tqdm import tqdm

from hdes.data.format import frame_paths, read_index, read_rgb, write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.benchmark import cpu_name
from hdes.deploy.predictor import Predictor
from hdes.perception.people import PeopleConfig, find_people
from hdes.perception.tracking import box_iou

PATHS = ("output size", "frame size")


def matched_errors(people, truth, min_iou: float = 0.3) -> dict[int, float]:
    """True person id -> (predicted - true) / true distance, for the people matched by box IoU."""
    if not people or not truth:
        return {}
    iou = box_iou(np.array([p.bbox for p in people], float), np.array([t.bbox for t in truth], float))
    return {truth[j].id: (people[i].distance_m - truth[j].distance_m) / truth[j].distance_m
            for i, j in zip(*linear_sum_assignment(-iou)) if iou[i, j] >= min_iou}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", help="default: the shipped weights")
    parser.add_argument("--clips", type=int, default=6)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--first-seed", type=int, default=9300)
    parser.add_argument("--input-size", metavar="HxW", help="the network's input (default: the model's)")
    parser.add_argument("--bands", default="0,0.0167,0.0333",
                        help="edge bands to compare, fractions of the image height (default: %(default)s: "
                             "none, one and two pixels of the 60-row output of a 120x160 input)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2, help="rendering processes")
    parser.add_argument("--clips-dir", type=Path, help="keep the rendered clips here (default: a temporary folder)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    input_hw = tuple(int(v) for v in args.input_size.split("x")) if args.input_size else None
    bands = [float(v) for v in args.bands.split(",")]
    predictor = Predictor(args.model, threads=args.threads, input_hw=input_hw)
    errors = {(path, band): {} for path in PATHS for band in bands}  # (clip, frame, person id) -> error
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.first_seed, args.first_seed + args.clips):
            config = SynthConfig(preset="cad60", frames=args.frames, seed=seed, sequence_length=args.frames,
                                 scenario="approach")
            clip = (args.clips_dir or Path(tmp)) / f"{config.scenario}-{seed}-{args.frames}"
            generate(config, clip, workers=args.workers, progress=False)
            for record in tqdm(read_index(clip), desc=f"clip {seed}"):
                prediction = predictor.predict(read_rgb(frame_paths(clip, record.frame)["rgb"]),
                                               intrinsics=record.intrinsics)
                for path, used in zip(PATHS, (prediction, prediction.to_frame())):
                    for band in bands:
                        people, _ = find_people(used.depth_m, used.person_mask, record.intrinsics,
                                                person_prob=used.person_prob, frame_hw=used.frame_hw,
                                                config=PeopleConfig(edge_band=band))
                        for person, error in matched_errors(people, list(record.people or ())).items():
                            errors[path, band][seed, record.frame, person] = error
    results = {"cpu": cpu_name(), "model": args.model or "shipped", "input_hw": input_hw or "the model's",
               "clips": f"{args.clips} approach clips, {args.frames} frames, seeds {args.first_seed}+", "statistics": {}}
    for band in bands:
        for path in PATHS:
            values = np.array(list(errors[path, band].values()))
            results["statistics"][f"{path}, edge band {band}"] = {
                "people": len(values), "median_abs_rel": round(float(np.median(np.abs(values))), 4),
                "median_rel_bias": round(float(np.median(values)), 4),
                # the spread left once the bias is divided out, as the fusion calibration does
                "rel_sigma": round(1.4826 * float(np.median(np.abs(values - np.median(values)))), 4)}
        fast, full = errors[PATHS[0], band], errors[PATHS[1], band]
        both = sorted(set(fast) & set(full))
        apart = np.array([(1 + full[key]) / (1 + fast[key]) - 1 for key in both])  # frame size / output size - 1
        results["statistics"][f"paths apart, edge band {band}"] = {
            "people": len(both), "median_abs_rel": round(float(np.median(np.abs(apart))), 4),
            "p95_abs_rel": round(float(np.percentile(np.abs(apart), 95)), 4),
            "max_abs_rel": round(float(np.abs(apart).max()), 4)}
    print(json.dumps(results, indent=2))
    if args.json:
        write_text(args.json, json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
