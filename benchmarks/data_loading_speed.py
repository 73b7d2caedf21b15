"""What share of a training step's CPU time goes to reading and decoding the frames' PNGs?

    python benchmarks/data_loading_speed.py runs/data/v3-cad60 runs/data/v2-train [--batch-size 16]

For each dataset, alternating blocks: decoding a batch (RGB, 16-bit depth and mask PNGs, as
`RGBDPersonDataset` reads them), the rest of the sample pipeline (resize to 120x160, flips,
canonical camera), and one fp32 training step of HDES-Net on such a batch. On a 2-core machine
the loader processes and the step share the cores, so the decode share of the sum is the share of
the step a pre-decoded (memory-mapped) cache could save at most. Say what else ran when quoting.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from hdes.data.dataset import RGBDPersonDataset
from hdes.data.transforms import Transform, TransformConfig
from hdes.losses import LossConfig, total_loss
from hdes.models import build


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("data", type=Path, nargs="+")
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--blocks", type=int, default=3)
    args = parser.parse_args()
    torch.manual_seed(0)
    model = build("hdesnet").to(memory_format=torch.channels_last).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-5)
    transform = Transform(TransformConfig(True, resize=(120, 160), canonical_focal_ratio=0.809375))
    for root in args.data:
        dataset = RGBDPersonDataset(root, "train")
        seconds = {"decode": 0.0, "transform": 0.0, "step": 0.0}
        index = 0
        for _ in range(args.blocks):
            start = time.perf_counter()
            samples = [dataset[(index + i) % len(dataset)] for i in range(args.batch_size)]
            seconds["decode"] += time.perf_counter() - start
            start = time.perf_counter()
            samples = [transform(s, torch.Generator().manual_seed(i)) for i, s in enumerate(samples)]
            batch = {k: torch.stack([s[k] for s in samples]) for k in ("image", "depth", "labels")}
            seconds["transform"] += time.perf_counter() - start
            start = time.perf_counter()
            outputs = model(batch["image"].contiguous(memory_format=torch.channels_last))
            loss = total_loss(outputs, batch["depth"], batch["labels"], LossConfig())["loss"]
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            seconds["step"] += time.perf_counter() - start
            index += args.batch_size
        per_batch = {k: 1000 * v / args.blocks for k, v in seconds.items()}
        total = sum(per_batch.values())
        size = f"{dataset.records[0].width}x{dataset.records[0].height}"
        print(f"{root} ({size}): per batch of {args.batch_size}: decode {per_batch['decode']:.0f} ms, "
              f"transform {per_batch['transform']:.0f} ms, training step {per_batch['step']:.0f} ms; "
              f"decode share {per_batch['decode'] / total:.1%} ({torch.get_num_threads()} threads)")


if __name__ == "__main__":
    main()
