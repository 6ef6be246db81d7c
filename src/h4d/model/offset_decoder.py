"""CAPE-style graph decoder: a latent (+ pose embedding) -> per-vertex canonical offsets.

fc to the coarsest level, then residual blocks that each up-sample to their level (the
hierarchy's levels are used coarse to fine, each by consecutive blocks), GroupNorm,
Chebyshev convolutions with 1, 2, 1 terms and a shortcut, with the pose embedding
concatenated to every vertex before every block; a final Chebyshev conv to 3 channels
plus a learned per-vertex bias.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from h4d.geometry.graph import ChebConv, sparse_matmul_vertex_major
from h4d.geometry.mesh_hierarchy import MeshHierarchy
from h4d.model.config import ShapeCompConfig
from h4d.model.group_norm import group_norm_vertex_major, group_norm_with_constant


def block_levels(num_blocks: int, num_levels: int) -> list[int]:
    """Mesh level of each block's output, coarse to fine, ending at level 0.
    8 blocks on 4 levels -> [3, 3, 2, 2, 1, 1, 0, 0]."""
    return [num_levels - 1 - (b * num_levels) // num_blocks for b in range(num_blocks)]


def _norm(channels: int, groups: int) -> nn.GroupNorm:
    return nn.GroupNorm(math.gcd(groups, channels), channels)


class GraphResBlock(nn.Module):
    """GN -> ReLU -> Cheb(K1, out/2) -> GN -> ReLU -> Cheb(K2, out/2) -> GN -> ReLU ->
    Cheb(K3, out), plus a 1-term Chebyshev (per-vertex linear) shortcut."""

    def __init__(self, in_channels: int, out_channels: int, orders: tuple[int, int, int], groups: int):
        super().__init__()
        mid = max(out_channels // 2, 1)
        self.norms = nn.ModuleList([_norm(in_channels, groups), _norm(mid, groups), _norm(mid, groups)])
        self.convs = nn.ModuleList(
            [
                ChebConv(in_channels, mid, orders[0]),
                ChebConv(mid, mid, orders[1]),
                ChebConv(mid, out_channels, orders[2]),
            ]
        )
        self.shortcut = None if in_channels == out_channels else ChebConv(in_channels, out_channels, 1)
        self.act = nn.ReLU()

    def forward(
        self, features: torch.Tensor, laplacian: torch.Tensor, constant: torch.Tensor | None = None
    ) -> torch.Tensor:
        """features (V, B, in), vertex-major -> (V, B, out). With `constant` (B, E), the input is
        [features (V, B, in − E), constant on every vertex] — the decoder's pose embedding —
        and, where the block's first conv and shortcut are per-vertex linear maps (the
        shipped configs), the concatenation is never built: its constant part goes through
        the norm and both linear maps as (B, E) (the same result, ~(in − E)/in of the work)."""
        first = self.convs[0]
        if constant is not None and (first.order > 1 or self.shortcut is None):
            features = torch.cat([features, constant[None].expand(features.shape[0], -1, -1)], dim=-1)
            constant = None
        if constant is None:
            x = features
            for norm, conv in zip(self.norms, self.convs):
                x = conv.forward_vertex_major(torch.relu_(group_norm_vertex_major(x, norm)), laplacian)
            return x + (features if self.shortcut is None else self.shortcut.forward_vertex_major(features))
        normed, normed_constant = group_norm_with_constant(features, constant, self.norms[0])
        x = _linear_with_constant(first, torch.relu_(normed), torch.relu(normed_constant))
        for norm, conv in zip(self.norms[1:], self.convs[1:]):
            x = conv.forward_vertex_major(torch.relu_(group_norm_vertex_major(x, norm)), laplacian)
        return x + _linear_with_constant(self.shortcut, features, constant)


def _linear_with_constant(conv: ChebConv, features: torch.Tensor, constant: torch.Tensor) -> torch.Tensor:
    """A 1-term ChebConv (per-vertex linear map) of [features (V, B, C), constant (B, E) on
    every vertex] -> (V, B, out): the constant channels' share is one (B, out) row per item."""
    num_vertices, batch, own = features.shape
    weight = conv.weight[0]  # (C + E, out)
    per_item = constant @ weight[own:]
    if conv.bias is not None:
        per_item = per_item + conv.bias
    out = (features.reshape(-1, own) @ weight[:own]).reshape(num_vertices, batch, -1)
    return out.add_(per_item)


class OffsetDecoder(nn.Module):
    def __init__(self, hierarchy: MeshHierarchy, config: ShapeCompConfig, num_pose_features: int):
        super().__init__()
        if hierarchy.num_levels != config.num_levels:
            raise ValueError(f"hierarchy has {hierarchy.num_levels} levels, config wants {config.num_levels}")
        self.config = config
        self.level_sizes = hierarchy.level_sizes
        self.levels = block_levels(len(config.block_widths), config.num_levels)
        for i, lap in enumerate(hierarchy.torch_laplacians()):
            self.register_buffer(f"laplacian_{i}", lap, persistent=False)
        for i, up in enumerate(hierarchy.torch_upsamplers()):
            self.register_buffer(f"upsample_{i}", up, persistent=False)
        emb = config.pose_embed_dim
        self.pose_embed = nn.Sequential(
            nn.Linear(num_pose_features, config.pose_embed_hidden),
            nn.LeakyReLU(0.2),
            nn.Linear(config.pose_embed_hidden, emb),
            nn.LeakyReLU(0.2),
        )
        coarsest = config.num_levels - 1
        self.fc = nn.Linear(config.latent_dim + emb, self.level_sizes[coarsest] * config.coarse_channels)
        widths = (config.coarse_channels,) + tuple(config.block_widths)
        self.blocks = nn.ModuleList(
            [
                GraphResBlock(widths[b] + emb, widths[b + 1], config.cheb_orders, config.norm_groups)
                for b in range(len(config.block_widths))
            ]
        )
        self.out_conv = ChebConv(widths[-1], 3, config.output_order)
        self.vertex_bias = nn.Parameter(torch.zeros(self.level_sizes[0], 3))

    def laplacian(self, level: int) -> torch.Tensor:
        return getattr(self, f"laplacian_{level}")

    def upsample(self, features: torch.Tensor, from_level: int, to_level: int) -> torch.Tensor:
        """Vertex-major features (V_from, B, C) -> (V_to, B, C)."""
        for level in range(from_level - 1, to_level - 1, -1):  # e.g. 3 -> 2 uses upsample_2
            features = sparse_matmul_vertex_major(getattr(self, f"upsample_{level}"), features)
        return features

    def forward(self, latent: torch.Tensor, pose_features: torch.Tensor) -> torch.Tensor:
        """latent (B, latent_dim), pose_features (B, P) -> offsets (B, V, 3) on level 0."""
        batch = latent.shape[0]
        pose = self.pose_embed(pose_features)  # (B, 32)
        level = self.config.num_levels - 1
        x = self.fc(torch.cat([latent, pose], dim=-1)).reshape(batch, self.level_sizes[level], -1)
        x = x.transpose(0, 1)  # vertex-major (V, B, C) from here on: sparse ops need no copies
        for block, block_level in zip(self.blocks, self.levels):
            x = self.upsample(x, level, block_level)
            level = block_level
            x = block(x, self.laplacian(level), constant=pose)  # the pose embedding on every vertex
        offsets = self.out_conv.forward_vertex_major(x, self.laplacian(0)) + self.vertex_bias[:, None]
        return offsets.transpose(0, 1)
