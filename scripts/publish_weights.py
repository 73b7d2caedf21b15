"""Publish a training run's weights into the repository, as every sitting must before it ends.

    python scripts/publish_weights.py runs/v3-hdesnet [--metric person_distance_rel] [--candidate best]

- checkpoints/hdesnet_latest_fp32.safetensors: RUN/last.pt as fp32 weights, always (overwritten in
  place): a fresh machine continues with `hdes train --init` from it.
- src/hdes/weights/hdesnet_cad60.safetensors (the shipped fp16 weights): RUN/best.pt (or
  RUN/last.pt with --candidate last: a short, noisy validation split can pick a mid-schedule
  step as best while the annealed last step is better on the selection sets), only if on both
  selection sets it beats the committed weights by --metric without a lower People IoU, or
  (since sitting 6, set before stage 7 was trained) it is worse by --metric by at most
  --tolerance while its People IoU is higher by at least --iou-margin. The selection sets:
  400 fresh CAD-60-like and 400 EPFL-like scenes at native resolution, one scene per frame
  (seeds 8000 and 8001: not the model card's test seeds 9000+, so the test sets never choose
  the weights; 200 each up to stage 8, whose medians moved by about half a point between
  near-equal weights: the first 200 scenes are the same). RUN's own validation split is scored
  and printed too, but does not decide: a split of 10-15 scenes in clips of 20 frames moved the shipped weights' distance error between
  8.9 % and 18.4 %, while the 200-scene set gives 13.9 %. All are scored here, on the same
  frames, with `hdes eval`'s code.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import torch

from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import load_checkpoint, save_weights
from hdes.engine.config import VAL_METRICS, TrainConfig
from hdes.engine.evaluate import run_evaluation
from hdes.metrics import paired_median_difference

LATEST = Path("checkpoints/hdesnet_latest_fp32.safetensors")
SELECTION = {"cad60": SynthConfig(preset="cad60", frames=400, seed=8000, sequence_length=1),
             "epfl": SynthConfig(preset="epfl", frames=400, seed=8001, sequence_length=1)}


def score(weights: Path, data: str, split: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results.json"
        run_evaluation(weights, Path(data), split=split, json_out=out, per_person=True)
        return json.loads(out.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--metric", default="person_distance_rel", choices=list(VAL_METRICS))
    parser.add_argument("--candidate", default="best", choices=("best", "last"), help="RUN/best.pt or RUN/last.pt")
    parser.add_argument("--tolerance", type=float, default=0.005,
                        help="how much worse by --metric, in its units, a candidate with better masks may be "
                             "(default: %(default)s, half a point of the relative distance error)")
    parser.add_argument("--iou-margin", type=float, default=0.02,
                        help="the People IoU gain that buys --tolerance (default: %(default)s, 2 points)")
    args = parser.parse_args()
    save_weights(LATEST, load_checkpoint(args.run / "last.pt"), dtype=torch.float32)
    print(f"wrote {LATEST}")
    chosen = load_checkpoint(args.run / f"{args.candidate}.pt")
    config = TrainConfig.from_dict(chosen["config"])
    sets = {f"{config.data} ({config.val_split}, reported only)": (config.data, config.val_split, False)}
    for name, synth in SELECTION.items():
        selection = Path(f"runs/selection-{name}-scenes")
        generate(synth, selection, workers=2)
        sets[str(selection)] = (selection, "all", True)
    higher = VAL_METRICS[args.metric]
    better = True
    with tempfile.TemporaryDirectory() as tmp:
        candidate = Path(tmp) / "candidate.safetensors"
        save_weights(candidate, chosen)  # fp16, scored as it would ship
        for label, (data, split, decides) in sets.items():
            new, old = score(candidate, data, split), score(default_model_path(), data, split)
            if decides:
                gain = (new[args.metric] - old[args.metric]) * (1 if higher else -1)  # > 0: the candidate is better
                iou_gain = new["people_iou"] - old["people_iou"]
                wins = (gain > 0 and iou_gain >= 0) or (gain >= -args.tolerance and iou_gain >= args.iou_margin)
                better = better and wins
            for name, results in (("committed", old), ("candidate", new)):
                print(f"{name}: {args.metric} {results[args.metric]:.4f}, People IoU {results['people_iou']:.4f}, "
                      f"RMSE {results['rmse']:.4f} m on {label}")
            difference, low, high = paired_median_difference(new["person_distance_rel_each"],
                                                             old["person_distance_rel_each"])
            print(f"paired: candidate - committed person distance error {100 * difference:+.2f} points "
                  f"(95 % bootstrap interval {100 * low:+.2f} to {100 * high:+.2f}) over {new['people']} people "
                  f"on {label}; reported, the rule above decides")
    if better:
        save_weights(default_model_path(), chosen)
        print(f"wrote {default_model_path()} (step {chosen.get('global_step')})")
    else:
        print("the committed weights stay: the candidate does not beat them on both selection sets "
              f"(--metric better with no lower People IoU, or at most {args.tolerance} worse with People IoU "
              f"{args.iou_margin} higher)")


if __name__ == "__main__":
    main()
