"""Motion-Comp: a GRU over [c_m, c_a, pose_t] that predicts a per-frame pose residual."""

from __future__ import annotations

import torch
from torch import nn

from h4d.model.gru_head import GRUHead


class MotionComp(nn.Module):
    def __init__(self, motion_dim: int, aux_dim: int = 128, pose_dim: int = 72, hidden: int = 512, layers: int = 2):
        super().__init__()
        self.gru = GRUHead(motion_dim + aux_dim + pose_dim, pose_dim, hidden, layers)
        # A zero read-out: stage 2 starts from stage 1's body exactly (no random residual to
        # unlearn first); the read-out's gradient is non-zero, so the residual still learns.
        nn.init.zeros_(self.gru.out.weight)
        nn.init.zeros_(self.gru.out.bias)

    def forward(self, c_m: torch.Tensor, c_a: torch.Tensor, poses_lmm: torch.Tensor) -> torch.Tensor:
        """c_m (B, K), c_a (B, A), poses_lmm (B, T, 72) -> residual (B, T, 72)."""
        frames = poses_lmm.shape[1]
        codes = torch.cat([c_m, c_a], dim=-1)[:, None].expand(-1, frames, -1)
        return self.gru(torch.cat([codes, poses_lmm], dim=-1))
