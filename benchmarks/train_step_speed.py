"""Training-step speed of HDES-Net on this machine: fp32 against bf16 autocast, side by side.

    python benchmarks/train_step_speed.py --steps 10 --batch-size 16 --size 120x160

Blocks of steps alternate between the precisions so that other load affects both alike; prints
images/s of each and their ratio. Numbers depend on what else runs: say so when quoting them.
"""

from __future__ import annotations

import argparse
import time
from contextlib import nullcontext

import torch

from hdes.losses import LossConfig, total_loss
from hdes.models import build
from hdes.models.summary import parse_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10, help="steps per block")
    parser.add_argument("--blocks", type=int, default=3)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--size", default="120x160", help="input HxW")
    args = parser.parse_args()
    height, width = parse_size(args.size)
    torch.manual_seed(0)
    model = build("hdesnet").to(memory_format=torch.channels_last).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    image = torch.rand(args.batch_size, 3, height, width).contiguous(memory_format=torch.channels_last)
    depth = torch.rand(args.batch_size, 1, height, width) * 5 + 0.5
    labels = (torch.rand(args.batch_size, height, width) < 0.1).long()
    modes = {"fp32": nullcontext, "bf16": lambda: torch.autocast("cpu", dtype=torch.bfloat16)}
    seconds = {name: 0.0 for name in modes}

    def step(autocast) -> None:
        with autocast():
            outputs = model(image)
        loss = total_loss({k: v.float() for k, v in outputs.items()}, depth, labels, LossConfig())["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    for name, autocast in modes.items():  # warm-up
        step(autocast)
    for _ in range(args.blocks):
        for name, autocast in modes.items():
            start = time.perf_counter()
            for _ in range(args.steps):
                step(autocast)
            seconds[name] += time.perf_counter() - start
    images = args.blocks * args.steps * args.batch_size
    for name in modes:
        print(f"{name}: {images / seconds[name]:.1f} images/s")
    print(f"bf16 / fp32 speed: {seconds['fp32'] / seconds['bf16']:.2f}x "
          f"({torch.get_num_threads()} threads, batch {args.batch_size}, {height}x{width})")


if __name__ == "__main__":
    main()
