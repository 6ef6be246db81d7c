"""The GRU block every H4D temporal module shares: a multi-layer GRU and a per-step
linear read-out (optionally after a ReLU)."""

from __future__ import annotations

import torch
from torch import nn


class GRUHead(nn.Module):
    def __init__(self, in_dim: int, out_dim: int, hidden: int = 512, layers: int = 2, relu: bool = False):
        super().__init__()
        self.gru = nn.GRU(in_dim, hidden, num_layers=layers, batch_first=True)
        self.act = nn.ReLU() if relu else nn.Identity()
        self.out = nn.Linear(hidden, out_dim)

    def forward(self, sequence: torch.Tensor) -> torch.Tensor:
        """sequence: (B, T, in_dim) -> (B, T, out_dim), one read-out per step."""
        states, _ = self.gru(sequence)
        return self.out(self.act(states))
