"""Chebyshev graph convolution on a fixed mesh graph, batched with one sparse matmul per order."""

from __future__ import annotations

import math

import torch
from torch import nn


def sparse_matmul_batched(matrix: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
    """matrix: sparse (R, V); features: (B, V, C) -> (B, R, C).

    The batch is folded into the channels so the whole batch costs one sparse matmul.
    """
    batch, num_vertices, channels = features.shape
    folded = features.permute(1, 0, 2).reshape(num_vertices, batch * channels)
    out = torch.sparse.mm(matrix, folded)
    return out.reshape(matrix.shape[0], batch, channels).permute(1, 0, 2)


class ChebConv(nn.Module):
    """y = sum_{k<K} T_k(L~) x W_k + b, with T_0 = I, T_1 = L~, T_k = 2 L~ T_{k-1} - T_{k-2}.

    `order` K is the number of Chebyshev terms (K = 1 is a per-vertex linear layer).
    The scaled Laplacian L~ (sparse (V, V)) is passed to forward, so one layer type serves
    every mesh level.
    """

    def __init__(self, in_channels: int, out_channels: int, order: int, bias: bool = True):
        super().__init__()
        if order < 1:
            raise ValueError(f"ChebConv order must be >= 1, got {order}")
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.order = order
        # One (K*in, out) matrix: the K Chebyshev terms are concatenated on the channel axis.
        self.weight = nn.Parameter(torch.empty(order * in_channels, out_channels))
        self.bias = nn.Parameter(torch.zeros(out_channels)) if bias else None
        bound = 1.0 / math.sqrt(order * in_channels)
        nn.init.uniform_(self.weight, -bound, bound)

    def forward(self, features: torch.Tensor, laplacian: torch.Tensor | None = None) -> torch.Tensor:
        """features: (B, V, in) -> (B, V, out). `laplacian` may be None only when order == 1."""
        if features.ndim != 3 or features.shape[-1] != self.in_channels:
            raise ValueError(f"ChebConv expects (B, V, {self.in_channels}), got {tuple(features.shape)}")
        terms = [features]
        if self.order > 1:
            if laplacian is None:
                raise ValueError("ChebConv with order > 1 needs the scaled Laplacian")
            terms.append(sparse_matmul_batched(laplacian, features))
            for _ in range(2, self.order):
                terms.append(2.0 * sparse_matmul_batched(laplacian, terms[-1]) - terms[-2])
        stacked = torch.cat(terms, dim=-1) if len(terms) > 1 else features
        out = stacked @ self.weight
        return out if self.bias is None else out + self.bias

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, order={self.order}"
