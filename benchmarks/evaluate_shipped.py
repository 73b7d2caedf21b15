"""Evaluate the shipped weights on fresh synthetic scenes: one test set per camera preset, plus
the cross-camera test (a 90 deg, 640x480 camera with and without its intrinsics).

    python benchmarks/evaluate_shipped.py [--frames 200] [--weights PATH] [--out docs/model_card_eval.json]
                                          [--figures docs/fresh_scenes.jpg] [--body-heights who] [--flip-average]

The test sets use seeds 9000 + k, which no training run uses, at each preset's native
resolution; the Predictor's resizing is reproduced by `hdes eval` (frames resized to the
model's input size). Every frame is its own scene (room, camera, people: sequence length 1), so
200 frames are 200 independent samples, not 10 clips of 20 near-duplicates. Every frame of a
fresh set is unseen, so all of them are evaluated. `--body-heights who` renders the sets' twins
with WHO-calibrated people (the same scenes; `hdes data synth --body-heights`) into NAME-who folders.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from hdes.data.format import read_rgb, write_image, write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.data.synth.presets import BODY_HEIGHTS
from hdes.deploy.predictor import default_model_path
from hdes.engine.evaluate import format_table, run_evaluation

#: test set -> (preset, seed); "robot" is the 90 deg 640x480 camera of the cross-camera test
TEST_SETS = {"cad60": ("cad60", 9000), "cad120": ("cad120", 9001), "epfl": ("epfl", 9002), "robot": ("robot", 9003)}
FIGURE_WIDTH_PX = 1200


def figure_sheet(panels: list[Path], out: Path) -> None:
    """Stack `hdes eval --figures` panel rows (RGB | depth GT | depth pred | segmentation | person
    depth) of several sets, each scaled to one width, into one picture."""
    rows = []
    for path in panels:
        row = read_rgb(path)
        height = round(row.shape[0] * FIGURE_WIDTH_PX / row.shape[1])
        rows.append(cv2.resize(row, (FIGURE_WIDTH_PX, height), interpolation=cv2.INTER_AREA))
    write_image(out, np.concatenate(rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--weights", type=Path, default=default_model_path())
    parser.add_argument("--work", type=Path, default=Path("runs/fresh_scenes"))
    parser.add_argument("--out", type=Path, default=Path("docs/model_card_eval.json"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sets", default=",".join(TEST_SETS),
                        help="comma-separated subset of: " + ", ".join(TEST_SETS))
    parser.add_argument("--figures", type=Path, help="a picture of 2 frames per set: prediction beside ground truth")
    parser.add_argument("--body-heights", default="uniform", choices=BODY_HEIGHTS,
                        help="how the people's ages and heights are drawn (hdes data synth --body-heights; "
                             "default: %(default)s)")
    parser.add_argument("--flip-average", action="store_true", help="score the weights averaged with the mirror "
                                                                    "image (hdes eval --flip-average)")
    args = parser.parse_args()
    results, panels = {}, []
    for set_name in args.sets.split(","):
        preset, seed = TEST_SETS[set_name]
        synth = SynthConfig(preset=preset, frames=args.frames, seed=seed, sequence_length=1,
                            body_heights=args.body_heights)
        name = set_name + synth.folder_suffix
        data = args.work / name
        generate(synth, data, workers=args.workers)
        runs = {name: True, f"{name}, intrinsics not given": False} if set_name == "robot" else {name: True}
        for label, use_intrinsics in runs.items():
            out = args.work / f"{label.replace(', ', '-').replace(' ', '_')}.json"
            figures = args.work / "figures" / out.stem if args.figures and use_intrinsics else None
            run_evaluation(args.weights, data, split="all", json_out=out, workers=args.workers,
                           use_intrinsics=use_intrinsics, figures=figures, flip_average=args.flip_average)
            results[label] = json.loads(out.read_text())
            if figures:
                panels += sorted(figures.glob("*.png"))[:2]
    write_text(args.out, json.dumps(results, indent=2) + "\n")
    if args.figures:
        figure_sheet(panels, args.figures)
    print(format_table(results, title="Metric"))


if __name__ == "__main__":
    main()
