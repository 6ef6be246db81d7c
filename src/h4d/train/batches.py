"""Resumable batch order: everything follows from the optimizer step.

With `steps_per_batch` optimizer steps per loaded batch, step s trains on batch
b = s // steps_per_batch, which is batch b % batches_per_epoch of epoch
b // batches_per_epoch. Each epoch's order is a `DistributedSampler` permutation
(seeded with seed + epoch, sharded by rank) and the dataset draws identities and points
from (seed, epoch, index), so a resumed run loads exactly the batches of an
uninterrupted one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from h4d.data.dataset import collate
from h4d.errors import InputError


@dataclass
class BatchPlan:
    dataset_size: int
    batch_size: int
    world_size: int = 1
    rank: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.batches_per_epoch < 1:
            raise InputError(
                f"{self.dataset_size} training windows cannot fill one batch of {self.batch_size} "
                f"on each of {self.world_size} processes"
            )

    @property
    def batches_per_epoch(self) -> int:
        # DistributedSampler(drop_last=True) gives each rank floor(size / world) windows
        return (self.dataset_size // self.world_size) // self.batch_size

    def position(self, batch_number: int) -> tuple[int, int]:
        """Global batch number -> (epoch, batch within the epoch)."""
        return divmod(batch_number, self.batches_per_epoch)

    def epoch_indices(self, epoch: int) -> list[int]:
        sampler = DistributedSampler(
            _Sized(self.dataset_size),
            num_replicas=self.world_size,
            rank=self.rank,
            shuffle=True,
            seed=self.seed,
            drop_last=True,
        )
        sampler.set_epoch(epoch)
        return list(sampler)

    def batches(self, epoch: int, start: int = 0) -> list[list[int]]:
        indices = self.epoch_indices(epoch)
        size = self.batch_size
        return [indices[b * size : (b + 1) * size] for b in range(start, self.batches_per_epoch)]


class _Sized:
    def __init__(self, size: int):
        self.size = size

    def __len__(self) -> int:
        return self.size


def iterate_batches(
    dataset: Dataset, plan: BatchPlan, first_batch: int, num_workers: int = 0
) -> Iterator[tuple[int, dict[str, torch.Tensor]]]:
    """(global batch number, batch) from `first_batch` on, forever (epoch after epoch)."""
    epoch, start = plan.position(first_batch)
    batch_number = first_batch
    while True:
        if hasattr(dataset, "set_epoch"):
            dataset.set_epoch(epoch)  # before the loader forks its workers
        loader = DataLoader(
            dataset,
            batch_sampler=plan.batches(epoch, start),
            collate_fn=collate,
            num_workers=num_workers,
            persistent_workers=False,
        )
        for batch in loader:
            yield batch_number, batch
            batch_number += 1
        epoch, start = epoch + 1, 0
