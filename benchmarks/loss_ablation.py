"""Short ablation of the loss (and of model options): which one ships, by its effect on person
distance error and People IoU.

    python benchmarks/loss_ablation.py --like runs/v4-hdesnet --init checkpoints/hdesnet_latest_fp32.safetensors \\
        --steps 300 --eval-data runs/selection-cad60-scenes runs/selection-epfl-scenes --out docs/loss_ablation.json

Each variant fine-tunes the same initial weights for the same steps, data order and augmentation
(real-photo compositing and zoom-out included) at a constant learning rate, then is scored on
every --eval-data set (all frames; default: the training data's validation split). --like takes
the data, augmentation and camera of a training run (RUN/last.pt, or the config a weights file
carries), so the ablation tests that run's recipe (with --data and --mix-data on other training
sets); without it, --data and the sitting-2 mix are used. Runs live in --work and resume
when rerun.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from hdes.data.format import write_text
from hdes.engine.checkpoint import load_checkpoint
from hdes.engine.config import TrainConfig, resolve_recipe
from hdes.engine.evaluate import format_table, run_evaluation
from hdes.engine.trainer import train

STAGE5 = dict(depth_loss="silog", person_depth_weight=2.0, person_distance_weight=1.0)  # the shipped recipe's loss
STAGE6 = {**STAGE5, "seg_at_label_size": True, "person_iou_weight": 1.0}  # stage 6's loss
STAGE8 = {**STAGE6, "person_distance_weight": 3.0, "model_options": {"refine": True}}  # stages 8-9
VARIANTS = {
    "paper (smooth L1)": dict(depth_loss="paper", person_depth_weight=0.0),
    "paper + person x3": dict(depth_loss="paper", person_depth_weight=2.0),
    "SILog": dict(depth_loss="silog", person_depth_weight=0.0),
    "SILog + person x3": dict(depth_loss="silog", person_depth_weight=2.0),
    "SILog + person x3 + person distance": STAGE5,
    "SILog + person x3 + person distance x3": {**STAGE5, "person_distance_weight": 3.0},
    "stage 5 + CE at label size": {**STAGE5, "seg_at_label_size": True},
    "stage 5 + CE at label size + person IoU": STAGE6,
    # a model option, not a loss: the stride-2 refinement of the segmentation, grown from --init
    "stage 6 loss + refine": {**STAGE6, "model_options": {"refine": True}},  # stage 7's
    "stage 7 + person distance x3": STAGE8,
    "stage 7 + person IoU x0.3": {**STAGE6, "person_iou_weight": 0.3, "model_options": {"refine": True}},
    # wider decoders (model options), grown from --init's 96 channels (`HDESNet.widened_state`)
    "stage 8 + decoder 128": {**STAGE8, "model_options": {"refine": True, "channels": 128}},
    "stage 8 + decoder 160": {**STAGE8, "model_options": {"refine": True, "channels": 160}},
}


def base_config(args: argparse.Namespace) -> TrainConfig:
    """The training configuration every variant shares, before its loss options."""
    recipe = resolve_recipe("finetune", epochs=1, batch_size=16, lr=args.lr, schedule="step", lr_gamma=1.0)
    if args.like:
        like = TrainConfig.from_dict(load_checkpoint(args.like / "last.pt" if args.like.is_dir() else args.like)["config"])
        data = {"data": str(args.data), "mix_data": tuple(str(d) for d in args.mix_data or ())} if args.data else {}
        return replace(like, out="", init=str(args.init), recipe=recipe, ckpt_every_steps=50, val_every_steps=0, **data)
    return TrainConfig(data=str(args.data), out="", init=str(args.init), resize=(120, 160), recipe=recipe,
                       canonical_focal_ratio=0.809375, photo_negatives=0.1, photo_backgrounds=0.3,
                       photo_textures=0.3, ckpt_every_steps=50)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--like", type=Path, help="a training run (its folder) or weights file whose recipe, data "
                                                  "and augmentation are used")
    parser.add_argument("--data", type=Path, help="the training data (with --like: instead of the recipe's)")
    parser.add_argument("--mix-data", type=Path, nargs="*", help="with --like and --data: the other training sets")
    parser.add_argument("--init", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--lr", type=float, default=5e-4)
    parser.add_argument("--eval-data", type=Path, nargs="+", help="sets scored on all their frames")
    parser.add_argument("--work", type=Path, default=Path("runs/loss_ablation"))
    parser.add_argument("--out", type=Path, default=Path("docs/loss_ablation.json"))
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated subset")
    args = parser.parse_args()
    if not (args.like or args.data):
        parser.error("give --like (a run or weights whose recipe to use), --data, or both")
    base = base_config(args)
    sets = {str(d): (d, "all") for d in args.eval_data} if args.eval_data else {base.data: (Path(base.data),
                                                                                             base.val_split)}
    results: dict[str, dict[str, dict]] = {name: {} for name in sets}
    for name in args.variants.split(","):
        run = args.work / name.replace(" ", "_").replace("(", "").replace(")", "").replace("+", "plus")
        config = replace(base, out=str(run), **VARIANTS[name])
        train(config, resume=(run / "last.pt").exists(), stop_after_steps=args.steps)
        for set_name, (data, split) in sets.items():
            scores = run / f"eval_{data.name}.json"
            run_evaluation(run / "last.pt", data, split=split, json_out=scores)
            results[set_name][name] = json.loads(scores.read_text())
    write_text(args.out, json.dumps({"steps": args.steps, "batch_size": 16, "lr": args.lr, "init": str(args.init),
                                     "like": str(args.like) if args.like else None, "data": base.data,
                                     "mix_data": list(base.mix_data), "results": results},
                                    indent=2) + "\n")
    for set_name, table in results.items():
        print(format_table(table, title=f"{set_name}: {args.steps} steps from {args.init.name}"))


if __name__ == "__main__":
    main()
