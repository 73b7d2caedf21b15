"""What share of a training step's CPU time goes to reading and decoding the frames' PNGs, and
what the memory-mapped frame cache (`hdes train --frame-cache`) saves.

    python benchmarks/data_loading_speed.py runs/data/v3-cad60 runs/data/v2-train [--batch-size 16]

For each dataset, alternating blocks: a batch decoded from PNGs (RGB, 16-bit depth, mask), the
rest of the sample pipeline (resize to 120x160, flips, canonical camera), the same batch read
from the frame cache at 120x160 with the same pipeline (its resize is then skipped), and one
fp32 training step of HDES-Net. On a 2-core machine the loader processes and the step share the
cores, so a loading cost is a share of the sum. The cache is built first if missing. Say what
else ran when quoting.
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

SIZE = (120, 160)  # the shipped model's input (H, W)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("data", type=Path, nargs="+")
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--blocks", type=int, default=3)
    args = parser.parse_args()
    torch.manual_seed(0)
    model = build("hdesnet").to(memory_format=torch.channels_last).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-5)
    transform = Transform(TransformConfig(True, resize=SIZE, canonical_focal_ratio=0.809375))
    for root in args.data:
        readers = {"png": RGBDPersonDataset(root, "train"),
                   "cache": RGBDPersonDataset(root, "train", cache_size=SIZE)}
        seconds = {"png": 0.0, "cache": 0.0, "step": 0.0}
        for block in range(args.blocks):
            indices = [(block * args.batch_size + i) % len(readers["png"]) for i in range(args.batch_size)]
            for name, dataset in readers.items():
                start = time.perf_counter()
                samples = [transform(dataset[i], torch.Generator().manual_seed(i)) for i in indices]
                batch = {k: torch.stack([s[k] for s in samples]) for k in ("image", "depth", "labels")}
                seconds[name] += time.perf_counter() - start
            start = time.perf_counter()
            outputs = model(batch["image"].contiguous(memory_format=torch.channels_last))
            loss = total_loss(outputs, batch["depth"], batch["labels"], LossConfig())["loss"]
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            seconds["step"] += time.perf_counter() - start
        ms = {k: 1000 * v / args.blocks for k, v in seconds.items()}
        record = readers["png"].records[0]
        print(f"{root} ({record.width}x{record.height}), per batch of {args.batch_size}: PNG decode + resize "
              f"{ms['png']:.0f} ms ({ms['png'] / (ms['png'] + ms['step']):.1%} of load + step), frame cache "
              f"{ms['cache']:.0f} ms ({ms['cache'] / (ms['cache'] + ms['step']):.1%}), training step "
              f"{ms['step']:.0f} ms ({torch.get_num_threads()} threads)")


if __name__ == "__main__":
    main()
