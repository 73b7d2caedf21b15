"""The paper's protocol on a CAD-60-like set: a few fixed rooms, one fixed camera and one person
each, split 9:1 by random frame; the shipped weights fine-tuned on the 90 %, scored on the 10 %.

    python benchmarks/paper_protocol.py [--frames 1000] [--steps 300] [--out docs/paper_protocol.json]

Random-frame splits put near-duplicates of every test frame (the next frame of the same clip)
into training, so these numbers flatter any model: trust the fresh-scene numbers of
benchmarks/evaluate_shipped.py. This script exists to put our numbers beside the paper's Table 6.
Resumable: rerun it after a kill.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hdes.data.format import write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import load_checkpoint
from hdes.engine.config import TrainConfig, resolve_recipe
from hdes.engine.evaluate import format_table, run_evaluation
from hdes.engine.trainer import train

PAPER_TABLE6 = {"rmse": 0.1526, "delta1": 0.9872, "people_iou": 0.9682}
#: what the fine-tune takes from the shipped weights' training: the architecture, the input size, the camera
#: and the loss
SHIPPED_FIELDS = ("model", "model_options", "resize", "canonical_focal_ratio", "depth_loss", "silog_lambda",
                  "person_depth_weight", "person_distance_weight", "seg_at_label_size", "person_iou_weight")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=1000, help="frames in all (5 rooms of frames/5)")
    parser.add_argument("--steps", type=int, default=300, help="fine-tuning steps of batch 16")
    parser.add_argument("--weights", type=Path, default=default_model_path())
    parser.add_argument("--work", type=Path, default=Path("runs/paper_protocol"))
    parser.add_argument("--out", type=Path, default=Path("docs/paper_protocol.json"))
    args = parser.parse_args()
    data = args.work / "cad60-5rooms"
    generate(SynthConfig(preset="cad60", frames=args.frames, seed=9100, sequence_length=args.frames // 5), data,
             workers=2, split_by="frame")
    run = args.work / "finetune"
    shipped = TrainConfig.from_dict(load_checkpoint(args.weights)["config"])
    config = TrainConfig(data=str(data), out=str(run), init=str(args.weights),
                         recipe=resolve_recipe("finetune", epochs=max(1, args.steps * 16 // int(args.frames * 0.9)),
                                               batch_size=16, lr=5e-4, schedule="cosine"),
                         ckpt_every_steps=50, **{name: getattr(shipped, name) for name in SHIPPED_FIELDS})
    train(config, resume=(run / "last.pt").exists(), stop_after_steps=args.steps)
    results = {}
    for name, weights in (("shipped, not fine-tuned", args.weights), ("fine-tuned on the 90 %", run / "last.pt")):
        out = args.work / f"{'shipped' if weights == args.weights else 'finetuned'}.json"
        run_evaluation(weights, data, split="test", json_out=out)
        results[name] = json.loads(out.read_text())
    results["paper, Table 6 (CAD-60)"] = dict(PAPER_TABLE6)
    write_text(args.out, json.dumps(results, indent=2) + "\n")
    print(format_table(results, title="paper's protocol"))


if __name__ == "__main__":
    main()
