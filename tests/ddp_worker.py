"""Run under torchrun by tests/test_training.py: train a few steps, save this rank's weights."""

import json
import sys
from pathlib import Path

import torch
import torch.distributed as dist

from hdes.engine.config import TrainConfig
from hdes.engine.trainer import train

config = TrainConfig.from_dict(json.loads(Path(sys.argv[1]).read_text()))
steps = int(sys.argv[2])
result = train(config, progress=False, stop_after_steps=steps)
rank = dist.get_rank() if dist.is_initialized() else 0
torch.save(result.model.state_dict(), Path(config.out) / f"rank{rank}.pt")
