"""Chebyshev graph convolution on a fixed mesh graph, batched with one sparse matmul per order.

Two layouts: batch-major (B, V, C), the public one, and vertex-major (V, B, C), which a
stack of graph layers should use: there the batch folds into the channels for free, so a
sparse matmul over the whole batch needs no copy.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def sparse_matmul_batched(matrix: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
    """matrix: sparse (R, V); features: (B, V, C) -> (B, R, C)."""
    return sparse_matmul_vertex_major(matrix, features.transpose(0, 1)).transpose(0, 1)


def sparse_matmul_vertex_major(matrix: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
    """matrix: sparse (R, V); features: (V, B, C) -> (R, B, C)."""
    num_vertices, batch, channels = features.shape
    out = torch.sparse.mm(matrix, features.reshape(num_vertices, batch * channels))
    return out.reshape(matrix.shape[0], batch, channels)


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
        self.weight = nn.Parameter(torch.empty(order, in_channels, out_channels))  # W_k per term
        self.bias = nn.Parameter(torch.zeros(out_channels)) if bias else None
        bound = 1.0 / math.sqrt(order * in_channels)
        nn.init.uniform_(self.weight, -bound, bound)

    def forward(self, features: torch.Tensor, laplacian: torch.Tensor | None = None) -> torch.Tensor:
        """features: (B, V, in) -> (B, V, out). `laplacian` may be None only when order == 1."""
        self._check(features)
        return self.forward_vertex_major(features.transpose(0, 1), laplacian).transpose(0, 1)

    def forward_vertex_major(self, features: torch.Tensor, laplacian: torch.Tensor | None = None) -> torch.Tensor:
        """features: (V, B, in) -> (V, B, out)."""
        self._check(features)
        num_vertices, batch, _ = features.shape
        term = features
        # Accumulate T_k x W_k term by term: no concatenated (V, B, K*in) copy; the bias rides
        # on the first GEMM (no separate pass over the output).
        flat = term.reshape(-1, self.in_channels)
        out = flat @ self.weight[0] if self.bias is None else torch.addmm(self.bias, flat, self.weight[0])
        if self.order > 1:
            if laplacian is None:
                raise ValueError("ChebConv with order > 1 needs the scaled Laplacian")
            previous, term = term, sparse_matmul_vertex_major(laplacian, term)
            out = out.addmm_(term.reshape(-1, self.in_channels), self.weight[1])
            for k in range(2, self.order):
                previous, term = term, 2.0 * sparse_matmul_vertex_major(laplacian, term) - previous
                out = out.addmm_(term.reshape(-1, self.in_channels), self.weight[k])
        return out.reshape(num_vertices, batch, self.out_channels)

    def _check(self, features: torch.Tensor) -> None:
        if features.ndim != 3 or features.shape[-1] != self.in_channels:
            raise ValueError(
                f"ChebConv expects 3-d features with {self.in_channels} channels, got {tuple(features.shape)}"
            )

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, order={self.order}"
