"""Deterministic, resumable, shardable data order and augmentation for training."""

from __future__ import annotations

import torch
from torch.utils.data import Dataset, Sampler

from ..data.transforms import Transform


class AugmentedDataset(Dataset):
    """Applies `transform` with an RNG seeded by (seed, epoch, index): the same sample gets the
    same augmentation whatever the worker count, process count or resume point."""

    def __init__(self, base: Dataset, transform: Transform, seed: int):
        self.base, self.transform, self.seed, self.epoch = base, transform, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.base)

    def __getitem__(self, index: int) -> dict:
        generator = torch.Generator().manual_seed((self.seed * 1_000_003 + self.epoch) * 10_000_019 + index)
        return self.transform(self.base[index], generator)


class EpochSampler(Sampler[int]):
    """A seeded permutation per epoch, sharded across `world` ranks (rank::world), trimmed so
    every rank gets the same number of whole batches; `skip_batches` resumes mid-epoch."""

    def __init__(self, size: int, batch_size: int, *, seed: int, rank: int = 0, world: int = 1, shuffle: bool = True):
        self.size, self.batch_size, self.seed = size, batch_size, seed
        self.rank, self.world, self.shuffle = rank, world, shuffle
        self.epoch, self.skip_batches = 0, 0

    def batches_per_epoch(self) -> int:
        return (self.size // self.world) // self.batch_size

    def set_epoch(self, epoch: int, skip_batches: int = 0) -> None:
        self.epoch, self.skip_batches = epoch, skip_batches

    def __iter__(self):
        if self.shuffle:
            order = torch.randperm(self.size, generator=torch.Generator().manual_seed(self.seed * 7919 + self.epoch))
        else:
            order = torch.arange(self.size)
        used = self.batches_per_epoch() * self.batch_size
        shard = order[self.rank::self.world][:used]
        return iter(shard[self.skip_batches * self.batch_size:].tolist())

    def __len__(self) -> int:
        return (self.batches_per_epoch() - self.skip_batches) * self.batch_size
