"""Shape-Comp: clothing offsets in the canonical pose, per frame, from c_a and the poses.

The 14 clothing joints' rotation matrices (126-d per frame) condition a GRU over
[c_a, rot14] that gives a per-frame clothing latent, which the CAPE-style graph decoder
turns into per-vertex offsets (REFERENCE.md, Shape-Comp).
"""

from __future__ import annotations

import torch
from torch import nn

from h4d.body.joints import CLOTHING_JOINTS
from h4d.body.rotations import axis_angle_to_matrix
from h4d.geometry.mesh_hierarchy import MeshHierarchy
from h4d.model.config import ShapeCompConfig
from h4d.model.gru_head import GRUHead
from h4d.model.offset_decoder import OffsetDecoder

NUM_POSE_FEATURES = 9 * len(CLOTHING_JOINTS)  # 126


def clothing_pose_features(poses: torch.Tensor) -> torch.Tensor:
    """poses (..., 72) axis-angle -> (..., 126) flattened rotations of the clothing joints."""
    rotations = axis_angle_to_matrix(poses.reshape(*poses.shape[:-1], -1, 3))  # (..., 24, 3, 3)
    return rotations[..., list(CLOTHING_JOINTS), :, :].reshape(*poses.shape[:-1], NUM_POSE_FEATURES)


class ShapeComp(nn.Module):
    def __init__(self, hierarchy: MeshHierarchy, config: ShapeCompConfig, aux_dim: int = 128, use_gru: bool = True):
        super().__init__()
        self.use_gru = use_gru
        if use_gru:
            self.gru = GRUHead(aux_dim + NUM_POSE_FEATURES, config.latent_dim, config.gru_hidden, config.gru_layers)
        else:  # per-frame CAPE-style baseline: the same latent for every frame
            self.latent = nn.Linear(aux_dim, config.latent_dim)
        self.decoder = OffsetDecoder(hierarchy, config, NUM_POSE_FEATURES)

    def forward(self, c_a: torch.Tensor, poses: torch.Tensor, frames: torch.Tensor | None = None) -> torch.Tensor:
        """c_a (B, A), poses (B, T, 72) -> offsets (B, T, V, 3) in the canonical pose, or
        (B, F, V, 3) for the frame indices `frames` (F,): the GRU still runs over all T
        frames, only the graph decoder (most of the cost) is restricted."""
        batch, length = poses.shape[:2]
        rot14 = clothing_pose_features(poses)  # (B, T, 126)
        if self.use_gru:
            latent = self.gru(torch.cat([c_a[:, None].expand(-1, length, -1), rot14], dim=-1))
        else:
            latent = self.latent(c_a)[:, None].expand(-1, length, -1)
        if frames is not None:
            latent, rot14 = latent[:, frames], rot14[:, frames]
        count = latent.shape[1]
        offsets = self.decoder(latent.reshape(batch * count, -1), rot14.reshape(batch * count, -1))
        return offsets.reshape(batch, count, -1, 3)
