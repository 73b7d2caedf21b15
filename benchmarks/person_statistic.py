"""How far each person's network distance is off, by the statistic that gives it, scored against
exact ground truth:

- "reported": the median predicted depth over the person's predicted mask at the model's output
  size, as `hdes run` reports it (the speed path, before fusion);
- "frame size": the same with the prediction upsampled bilinearly to the frame first (the old path);
- "true mask": the median predicted depth (upsampled) over the person's true pixels, as
  `hdes eval` and the selection sets of scripts/publish_weights.py score it.

    python benchmarks/person_statistic.py [--models shipped,W ...] [--data DIR ...]
                                          [--clips 6 --frames 60 --first-seed 9300] [--clips-dir runs/tracking_clips]

Frames: rendered sets (--data, any set whose records list their people), or by default the
development clips of benchmarks/tracking_fusion.py (approach scenario, CAD-60-like, seeds 9300+,
never used for training or for the reported tables). Each frame's predicted people are matched to
the true ones by box IoU (Hungarian, IoU >= 0.3); a true person's distance is the median of its
exact depth over its visible pixels. Per weights and statistic: the people matched, the median
|relative error|, the median relative error (bias) and the robust spread about it (what is left
once the fusion calibration divides the bias out), and the share of frames where the two paths
part by more than 5 % (tests/test_run.py's speed-path check until sitting 16); per statistic, each
further weights against the first on the people both matched: the paired difference of the median
|relative error| with its 95 % bootstrap interval (`hdes.metrics.paired_median_difference`), people
resampled, and scenes resampled (the frames of a clip show one scene, so its people are not independent samples).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment
from tqdm import tqdm

from hdes.data.format import frame_paths, read_index, read_mask, read_rgb, write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.benchmark import cpu_name
from hdes.deploy.predictor import Predictor
from hdes.metrics import paired_median_difference
from hdes.perception.people import find_people
from hdes.perception.boxes import box_iou

STATISTICS = ("reported", "frame size", "true mask")
PARTED_MIN_PIXELS, PARTED_BY = 400, 0.05  # the speed-path check of tests/test_run.py until sitting 16


def frame_errors(predictor: Predictor, root: Path, record) -> tuple[dict[str, dict[int, float]], bool | None]:
    """For one frame of the set at root: statistic -> true person id -> (estimate - truth) / truth; and
    whether the two paths part there as tests/test_run.py checked them until sitting 16 (a person of at
    least PARTED_MIN_PIXELS found at the frame's size without a match at the output size, box IoU >= 0.5,
    within PARTED_BY), None when the frame has no such person."""
    paths = frame_paths(root, record.frame)
    prediction = predictor.predict(read_rgb(paths["rgb"]), intrinsics=record.intrinsics)
    full = prediction.to_frame()
    truth = list(record.people or ())
    true_ids = read_mask(paths["mask"])
    errors = {name: {} for name in STATISTICS}
    found = {}
    for name, used in (("reported", prediction), ("frame size", full)):
        people, _ = find_people(used.depth_m, used.person_mask, record.intrinsics, person_prob=used.person_prob,
                                frame_hw=used.frame_hw)
        found[name] = people
        if not people or not truth:
            continue
        iou = box_iou(np.array([p.bbox for p in people], float), np.array([t.bbox for t in truth], float))
        for i, j in zip(*linear_sum_assignment(-iou)):
            if iou[i, j] >= 0.3:
                errors[name][truth[j].id] = people[i].distance_m / truth[j].distance_m - 1
    for person in truth:
        depth = full.depth_m[true_ids == person.id]
        if len(depth):
            errors["true mask"][person.id] = float(np.median(depth)) / person.distance_m - 1
    return errors, _paths_part(found["reported"], found["frame size"])


def _paths_part(fast: list, slow: list) -> bool | None:
    big = [p for p in slow if p.pixels >= PARTED_MIN_PIXELS]
    if not big:
        return None
    if not fast:
        return True
    iou = box_iou(np.array([p.bbox for p in big], float), np.array([p.bbox for p in fast], float))
    match = iou.argmax(axis=1)
    return any(iou[i, m] < 0.5 or abs(fast[m].distance_m / person.distance_m - 1) > PARTED_BY
               for i, (person, m) in enumerate(zip(big, match)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", default="shipped", help="comma-separated weights; 'shipped': the shipped "
                                                            "ones (default: %(default)s); the first is the baseline")
    parser.add_argument("--data", type=Path, nargs="+", help="rendered sets (default: the development clips)")
    parser.add_argument("--clips", type=int, default=6)
    parser.add_argument("--frames", type=int, default=60, help="frames per development clip")
    parser.add_argument("--first-seed", type=int, default=9300)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2, help="rendering processes")
    parser.add_argument("--clips-dir", type=Path, help="keep the rendered clips here (default: a temporary folder)")
    parser.add_argument("--note", default="", help="what else ran on the machine (kept in the JSON)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    models = args.models.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        sets = args.data
        if not sets:
            sets = []
            for seed in range(args.first_seed, args.first_seed + args.clips):
                config = SynthConfig(preset="cad60", frames=args.frames, seed=seed, sequence_length=args.frames,
                                     scenario="approach")
                sets.append((args.clips_dir or Path(tmp)) / f"{config.scenario}-{seed}-{args.frames}")
                generate(config, sets[-1], workers=args.workers, progress=False)
        errors = {}  # model -> statistic -> (set, frame, person id) -> relative error
        scene = {}  # (set, frame) -> its scene (the set's sequence): the frames of one clip are not independent
        parted = {model: {} for model in models}  # model -> (set, frame) -> whether the two paths part there
        for model in models:
            predictor = Predictor(None if model == "shipped" else model, threads=args.threads)
            errors[model] = {name: {} for name in STATISTICS}
            for root in sets:
                for record in tqdm(read_index(root), desc=f"{Path(model).name}: {root.name}"):
                    scene[str(root), record.frame] = f"{root}/{record.sequence}"
                    found, parted[model][str(root), record.frame] = frame_errors(predictor, root, record)
                    for name, each in found.items():
                        errors[model][name].update({(str(root), record.frame, pid): e for pid, e in each.items()})
    results = {"cpu": cpu_name(), "note": args.note, "sets": [str(s) for s in sets], "models": models,
               "statistics": {}, "paired": {}}
    for model in models:
        for name in STATISTICS:
            values = np.array(list(errors[model][name].values()))
            results["statistics"][f"{model}: {name}"] = {
                "people": len(values), "median_abs_rel": round(float(np.median(np.abs(values))), 4),
                "median_rel_bias": round(float(np.median(values)), 4),
                "rel_sigma": round(1.4826 * float(np.median(np.abs(values - np.median(values)))), 4)}
        checked = [v for v in parted[model].values() if v is not None]
        results["statistics"][f"{model}: paths part"] = {
            "frames_checked": len(checked), "share_parted": round(float(np.mean(checked)), 4) if checked else None}
    for model in models[1:]:
        for name in STATISTICS:
            new, old = errors[model][name], errors[models[0]][name]
            both = sorted(set(new) & set(old))
            pairs = [abs(new[k]) for k in both], [abs(old[k]) for k in both]
            difference, low, high = paired_median_difference(*pairs)
            scenes = [scene[k[:2]] for k in both]
            _, scene_low, scene_high = paired_median_difference(*pairs, groups=scenes, resamples=1000)
            results["paired"][f"{model} - {models[0]}: {name}"] = {
                "people": len(both), "scenes": len(set(scenes)), "difference": round(difference, 4),
                "interval_95": [round(low, 4), round(high, 4)],
                "interval_95_scenes_resampled": [round(scene_low, 4), round(scene_high, 4)]}
    print(json.dumps(results, indent=2))
    if args.json:
        write_text(args.json, json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
