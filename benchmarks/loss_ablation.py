"""Short ablation of the depth loss: which one ships, by its effect on person distance error and People IoU.

    python benchmarks/loss_ablation.py --data runs/data/v2-train --init src/hdes/weights/hdesnet_cad60.safetensors \\
        --steps 150 --out docs/loss_ablation.json

Each variant fine-tunes the same initial weights for the same steps, data order and augmentation
(real-photo compositing included) at a constant learning rate, then is scored on the data's
validation split. Runs live in --work and resume when rerun.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from hdes.engine.config import TrainConfig, resolve_recipe
from hdes.engine.evaluate import format_table, run_evaluation
from hdes.engine.trainer import train

VARIANTS = {
    "paper (smooth L1)": dict(depth_loss="paper"),
    "paper + person x3": dict(depth_loss="paper", person_depth_weight=2.0),
    "SILog": dict(depth_loss="silog"),
    "SILog + person x3": dict(depth_loss="silog", person_depth_weight=2.0),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--init", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--lr", type=float, default=5e-4)
    parser.add_argument("--work", type=Path, default=Path("runs/loss_ablation"))
    parser.add_argument("--out", type=Path, default=Path("docs/loss_ablation.json"))
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated subset")
    args = parser.parse_args()
    base = TrainConfig(data=str(args.data), out="", init=str(args.init), resize=(120, 160),
                       recipe=resolve_recipe("finetune", epochs=1, batch_size=16, lr=args.lr, schedule="step",
                                             lr_gamma=1.0), canonical_focal_ratio=0.809375, photo_negatives=0.1,
                       photo_backgrounds=0.3, photo_textures=0.3, ckpt_every_steps=50)
    results = {}
    for name in args.variants.split(","):
        run = args.work / name.replace(" ", "_").replace("(", "").replace(")", "").replace("+", "plus")
        config = replace(base, out=str(run), **VARIANTS[name])
        resume = (run / "last.pt").exists()
        train(config, resume=resume, stop_after_steps=args.steps)
        scores = run / "val.json"
        run_evaluation(run / "last.pt", args.data, split=config.val_split, json_out=scores)
        results[name] = json.loads(scores.read_text())
    args.out.write_text(json.dumps({"steps": args.steps, "batch_size": 16, "lr": args.lr, "results": results},
                                   indent=2) + "\n")
    print(format_table(results, title=f"{args.steps} steps from {args.init.name}"))


if __name__ == "__main__":
    main()
