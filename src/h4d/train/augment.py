"""Training-time augmentation: a random turn of the whole window about the vertical axis.

Inputs have the global translation removed (`v_posed - transl`), so every frame's pelvis
sits at the shaped body's rest pelvis J_0(beta). Turning the points, the target meshes and
keypoints by R_y about the vertical line through J_0, and the root of every frame's pose
to R_y R_root, gives a window the body model reproduces exactly: LBS rotates about J_0.
Clothing offsets live in the canonical pose and do not change.
"""

from __future__ import annotations

import torch

from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from h4d.data.dataset import Batch


def yaw_matrices(yaw: torch.Tensor) -> torch.Tensor:
    """(B,) angles in radians -> (B, 3, 3) rotations about +Y (the body's up axis)."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    one, zero = torch.ones_like(yaw), torch.zeros_like(yaw)
    return torch.stack([c, zero, s, zero, one, zero, -s, zero, c], dim=-1).reshape(-1, 3, 3)


def turn_points(points: torch.Tensor, rotation: torch.Tensor, pivot: torch.Tensor) -> torch.Tensor:
    """points (B, ..., 3) turned by rotation (B, 3, 3) about the vertical line through pivot (B, 3)."""
    axis_point = pivot.clone()
    axis_point[:, 1] = 0.0
    shape = (points.shape[0],) + (1,) * (points.ndim - 2) + (3,)
    centre = axis_point.reshape(shape)
    flat = (points - centre).reshape(points.shape[0], -1, 3)
    return (flat @ rotation.transpose(1, 2)).reshape(points.shape) + centre


def turn_poses(poses: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """poses (B, T, 72) with every frame's root orientation pre-multiplied by rotation (B, 3, 3)."""
    root = axis_angle_to_matrix(poses[..., :3])  # (B, T, 3, 3)
    turned = matrix_to_axis_angle(rotation[:, None] @ root)
    return torch.cat([turned, poses[..., 3:]], dim=-1)


def augment_yaw(batch: Batch, yaw: torch.Tensor) -> Batch:
    """A copy of a training batch (points, vertices_naked, keypoints, poses turned; betas and
    canonical offsets kept) turned by `yaw` (B,) radians about the vertical axis through
    each window's pelvis."""
    rotation = yaw_matrices(yaw.to(batch.points.dtype))
    pivot = batch.keypoints[:, 0, 0]  # (B, 3) the pelvis, the same in every frame
    return batch.replace(
        points=turn_points(batch.points, rotation, pivot),
        vertices_naked=turn_points(batch.vertices_naked, rotation, pivot),
        keypoints=turn_points(batch.keypoints, rotation, pivot),
        poses=turn_poses(batch.poses, rotation),
    )
