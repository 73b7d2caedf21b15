"""Evaluate the shipped weights on freshly generated synthetic test sets (one per preset).

    python benchmarks/evaluate_shipped.py [--frames 200] [--weights PATH] [--out docs/model_card_eval.json]

The test sets use seed 9000 + k, which no training run uses, and are rendered at each preset's
native resolution; the Predictor resizes frames to the model's input size.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.predictor import default_model_path
from hdes.engine.evaluate import format_table, run_evaluation

PRESETS = ("cad60", "cad120", "epfl")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--weights", type=Path, default=default_model_path())
    parser.add_argument("--work", type=Path, default=Path("runs/model_card"))
    parser.add_argument("--out", type=Path, default=Path("docs/model_card_eval.json"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    results = {}
    for k, preset in enumerate(PRESETS):
        data = args.work / preset
        generate(SynthConfig(preset=preset, frames=args.frames, seed=9000 + k), data, workers=args.workers)
        # every frame of a fresh set is unseen: evaluate them all
        run_evaluation(args.weights, data, split="all", json_out=args.work / f"{preset}.json", workers=args.workers)
        results[preset] = json.loads((args.work / f"{preset}.json").read_text())
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(format_table(results, title="Metric"))


if __name__ == "__main__":
    main()
