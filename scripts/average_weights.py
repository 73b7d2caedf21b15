"""Average weights of one training trajectory (a "model soup") and judge the average like a stage.

    python scripts/average_weights.py A.safetensors B.safetensors [...] [--out AVERAGE.safetensors]
                                      [--batch-norm-frames 2000] [--against SHIPPED.safetensors]

Every floating-point tensor (batch-norm statistics included, unless --batch-norm-frames recomputes
them on training frames) is the uniform mean of the inputs'; the others are the last input's. The
average is scored in fp16 against the committed shipped weights (--against: another shipped file) by
scripts/publish_weights.py's selection rule, on the same selection sets, and the rule's verdict is
printed. Nothing in the repository is written; --out keeps the average as fp32 weights, e.g. for
`hdes train --init` or for scripts/publish_weights.py through a run folder. The inputs must share one
architecture: stages that continue one another (the fp32 weights that TRAINING.md names by commit).
Sitting 20 tried stages 18+19 and 17+18+19: docs/TRAINING.md.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch

from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import CheckpointError, load_checkpoint, save_weights
from publish_weights import judge


def average(checkpoints: list[dict]) -> dict:
    """The uniform mean of the checkpoints' floating-point tensors, the rest and the config from the
    last; no run's results, progress or fusion calibration (the average was never trained or calibrated)."""
    last = checkpoints[-1]
    for checkpoint in checkpoints[:-1]:
        if checkpoint["model"].keys() != last["model"].keys() or any(
                checkpoint["model"][k].shape != v.shape for k, v in last["model"].items()):
            raise CheckpointError(f"{checkpoint['path']}: its tensors do not match {last['path']}'s; "
                                  f"average only weights of one architecture")
    model = {k: torch.stack([c["model"][k].float() for c in checkpoints]).mean(0) if v.is_floating_point() else v
             for k, v in last["model"].items()}
    return {"model": model, "config": last["config"], "results": {}}


def reestimate_batch_norm(averaged: dict, frames: int) -> dict:
    """The average with its batch-norm running statistics recomputed, as cumulative means over the
    first `frames` training samples of the run its config names (its sets, transform and seed), as
    `torch.optim.swa_utils.update_bn` does after SWA: averaged statistics are not those of the
    averaged network's own activations (docs/TRAINING.md, sitting 32, item 7)."""
    from dataclasses import replace

    from torch import nn
    from tqdm import tqdm

    from hdes.engine.config import TrainConfig
    from hdes.engine.distributed import setup
    from hdes.engine.trainer import build_loaders
    from hdes.models import build

    config = TrainConfig.from_dict(averaged["config"])
    config = replace(config, device="cpu", workers=min(config.workers, 2))
    model = build(config.model, **config.model_options)
    model.load_state_dict(averaged["model"])
    for norm in (m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)):
        norm.reset_running_stats()
        norm.momentum = None  # cumulative mean over every batch seen
    model.train()
    seen = 0
    with torch.no_grad():
        for batch in tqdm(build_loaders(config, setup("cpu"))[0], desc="batch-norm statistics",
                          total=-(-frames // config.recipe.batch_size), unit="batch"):
            model(batch["image"])
            seen += len(batch["image"])
            if seen >= frames:
                break
    return {**averaged, "model": model.state_dict()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("weights", type=Path, nargs="+", help="two or more weights files of one architecture")
    parser.add_argument("--out", type=Path, help="also keep the average here, as fp32 .safetensors")
    parser.add_argument("--batch-norm-frames", type=int, default=0, metavar="N",
                        help="recompute the batch-norm statistics on the first N training samples of the last "
                             "input's run (its sets must be on this machine; default: keep the averaged ones)")
    parser.add_argument("--against", type=Path, default=default_model_path(),
                        help="the shipped weights the average is judged against (default: the default weights)")
    args = parser.parse_args()
    if len(args.weights) < 2:
        parser.error("give two or more weights files to average")
    try:
        averaged = average([load_checkpoint(path) for path in args.weights])
        if args.batch_norm_frames:
            averaged = reestimate_batch_norm(averaged, args.batch_norm_frames)
    except (CheckpointError, ValueError) as error:
        raise SystemExit(f"average_weights: {error}") from None
    if args.out:
        save_weights(args.out, averaged, dtype=torch.float32)
        print(f"wrote {args.out}")
    with tempfile.TemporaryDirectory() as tmp:
        candidate = Path(tmp) / "average.safetensors"
        save_weights(candidate, averaged)  # fp16, scored as it would ship
        reasons = judge(candidate, args.against)
    print("the average would not ship: " + "; ".join(reasons) if reasons else "the average passes the selection rule")


if __name__ == "__main__":
    main()
