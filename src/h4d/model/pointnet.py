"""PointNet feature extractors with max-pool-and-concat (Occupancy Flow's spatial encoder
family). They take any number of points: every reduction over points is a max.

A layer applied to cat([x, max_pool(x)]) is evaluated as x W_a + max_pool(x) W_b: the
pooled half is one row per cloud, so the (B, N, 2C) concatenation is never built and
that half of the matmul costs nothing per point. The parameters and the function are
exactly those of the concatenated form.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def linear_on_pool_concat(layer: nn.Linear, features: torch.Tensor, pooled: torch.Tensor) -> torch.Tensor:
    """layer(cat([features, pooled.expand_as(features)], -1)) without the concatenation.
    features (B, N, C), pooled (B, 1, C), layer: Linear(2C, out)."""
    channels = features.shape[-1]
    per_cloud = F.linear(pooled, layer.weight[:, channels:], layer.bias)  # (B, 1, out)
    return F.linear(features, layer.weight[:, :channels]).add_(per_cloud)


class ResnetBlockFC(nn.Module):
    """x + fc_1(relu(fc_0(relu(x)))), with a linear shortcut when the widths differ."""

    def __init__(self, size_in: int, size_out: int):
        super().__init__()
        size_hidden = min(size_in, size_out)
        self.fc_0 = nn.Linear(size_in, size_hidden)
        self.fc_1 = nn.Linear(size_hidden, size_out)
        self.shortcut = None if size_in == size_out else nn.Linear(size_in, size_out, bias=False)
        self.act = nn.ReLU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        residual = self.fc_1(self.act(self.fc_0(self.act(x))))
        return residual + (x if self.shortcut is None else self.shortcut(x))

    def forward_pool_concat(self, features: torch.Tensor, pooled: torch.Tensor) -> torch.Tensor:
        """forward(cat([features, pooled.expand_as(features)], -1)), without building it."""
        # relu(cat(a, b)) = cat(relu(a), relu(b)), so both halves split cleanly.
        hidden = linear_on_pool_concat(self.fc_0, self.act(features), self.act(pooled))
        residual = self.fc_1(self.act(hidden))
        if self.shortcut is None:
            return residual + torch.cat([features, pooled.expand_as(features)], dim=-1)
        return residual.add_(linear_on_pool_concat(self.shortcut, features, pooled))


def max_pool(features: torch.Tensor) -> torch.Tensor:
    """(B, N, C) -> (B, 1, C), the max over points."""
    return features.max(dim=1, keepdim=True).values


class ResnetPointNet(nn.Module):
    """fc_pos in -> 2h, `num_blocks` residual blocks 2h -> h with pool-concat between them,
    a final max-pool and fc_c h -> code."""

    def __init__(self, code_dim: int, in_dim: int = 3, hidden: int = 128, num_blocks: int = 5):
        super().__init__()
        self.fc_pos = nn.Linear(in_dim, 2 * hidden)
        self.blocks = nn.ModuleList([ResnetBlockFC(2 * hidden, hidden) for _ in range(num_blocks)])
        self.fc_c = nn.Linear(hidden, code_dim)
        self.act = nn.ReLU()

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """points: (B, N, in_dim) -> (B, code_dim)."""
        features = self.blocks[0](self.fc_pos(points))  # (B, N, h)
        for block in self.blocks[1:]:
            features = block.forward_pool_concat(features, max_pool(features))
        return self.fc_c(self.act(features.max(dim=1).values))


LOCAL_SCALE_M = 0.05  # the length unit of ShallowPointNet's local branch (~8 neighbours' reach at 1024 points)


class ShallowPointNet(nn.Module):
    """fc_pos 3 -> 2h, `num_layers` FC layers (2h -> h) with pool-concat between them,
    a max-pool and fc_c -> code: the per-frame feature of the temporal encoders.

    `pool_width` (default h) widens only the last per-point layer, i.e. the max-pooled
    descriptor a frame is summarised by: a wide final layer before the max is PointNet's
    own design, and it is cheap here because the pooled half of every layer is per cloud."""

    def __init__(
        self,
        code_dim: int = 128,
        in_dim: int = 3,
        hidden: int = 128,
        num_layers: int = 3,
        pool_width: int | None = None,
        local_k: int = 0,
        local_width: int = 16,
    ):
        super().__init__()
        pool_width = pool_width or hidden
        self.fc_pos = nn.Linear(in_dim, 2 * hidden)
        # Optional local geometry (beyond the paper): per point, max over its `local_k` nearest
        # neighbours of a linear map of their offsets (a learned support function of the local
        # surface patch: its extent in `local_width` directions), mixed into fc_pos's output.
        # The mix starts at zero, so a network warm-started without it computes the same.
        # Offsets are read in units of LOCAL_SCALE_M (neighbours are centimetres apart: in
        # metres the branch's output is ~100x smaller than fc_pos's and barely learns).
        self.local_k = int(local_k)
        self.local = self.local_out = None
        if self.local_k:
            self.local = nn.Linear(in_dim, local_width, bias=False)
            self.local_out = nn.Linear(local_width, 2 * hidden, bias=False)
            nn.init.zeros_(self.local_out.weight)
        widths = [hidden] * (num_layers - 1) + [pool_width]
        self.layers = nn.ModuleList([nn.Linear(2 * hidden, width) for width in widths])
        self.fc_c = nn.Linear(pool_width, code_dim)
        self.act = nn.ReLU()

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """points: (B, N, in_dim) -> (B, code_dim)."""
        return self.forward_with_points(points)[0]

    def forward_with_points(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """points: (B, N, in_dim) -> code (B, code_dim), and the per-point features of the
        last layer (B, N, pool_width), after the ReLU, that the code max-pools."""
        first = self.fc_pos(points)  # (B, N, 2h)
        if self.local_k:
            first = first + self.local_out(self.act(self.local_patch(points)))
        features = self.layers[0](self.act(first))  # (B, N, h)
        for layer in self.layers[1:]:
            features = self.act(features)
            features = linear_on_pool_concat(layer, features, max_pool(features))
        per_point = self.act(features)
        return self.fc_c(per_point.max(dim=1).values), per_point

    def local_patch(self, points: torch.Tensor) -> torch.Tensor:
        """points (B, N, 3) -> (B, N, local_width): max over each point's neighbours of
        local((x_j - x_i) / LOCAL_SCALE_M) = local(x_j / s) - local(x_i / s)."""
        from h4d.geometry.knn import neighbour_indices

        neighbours = neighbour_indices(points[..., :3], self.local_k)  # (B, N, k)
        projected = self.local(points / LOCAL_SCALE_M)  # (B, N, W)
        batch, n, k = neighbours.shape
        gathered = projected.gather(1, neighbours.reshape(batch, n * k, 1).expand(-1, -1, projected.shape[-1]))
        return gathered.reshape(batch, n, k, -1).max(dim=2).values - projected
