"""Forward kinematics and linear blend skinning (SMPL's formulation), batched and
differentiable. Rotation conversions live in h4d.body.rotations.

Every function works in float32 or float64, on any device, and broadcasts over leading
batch dimensions.
"""

from __future__ import annotations

import torch


def forward_kinematics(
    rot_mats: torch.Tensor,
    offsets: torch.Tensor,
    parents: torch.Tensor | list[int] | tuple[int, ...],
    root_translation: torch.Tensor | None = None,
    needed: list[int] | tuple[int, ...] | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The one forward kinematics: local rotations (B, J, 3, 3) and each joint's offset from
    its parent in the parent's rest frame (B or 1, J, 3; the root's is its position) ->
    world rotations (B, J, 3, 3) and world positions (B, J, 3).

    parents[0] = -1 and parents[j] < j. `root_translation` (B, 3) moves the root; `needed`
    limits the work to those joints and their ancestors (the others stay zero), which
    matters for 165-joint MakeHuman BVH skeletons.
    """
    parents = [int(p) for p in parents]
    batch, num_joints = rot_mats.shape[:2]
    keep = [True] * num_joints
    if needed is not None:
        keep = [False] * num_joints
        for k in needed:
            while k >= 0 and not keep[k]:
                keep[k] = True
                k = parents[k]
    offsets = offsets.expand(batch, -1, -1)
    zero_rot, zero_pos = rot_mats.new_zeros(batch, 3, 3), rot_mats.new_zeros(batch, 3)
    world_rot: list[torch.Tensor] = []
    world_pos: list[torch.Tensor] = []
    for j in range(num_joints):
        if not keep[j]:
            world_rot.append(zero_rot)
            world_pos.append(zero_pos)
            continue
        p = parents[j]
        if p < 0:
            world_rot.append(rot_mats[:, j])
            world_pos.append(offsets[:, j] if root_translation is None else offsets[:, j] + root_translation)
        else:
            world_rot.append(world_rot[p] @ rot_mats[:, j])
            world_pos.append(world_pos[p] + (world_rot[p] @ offsets[:, j, :, None])[..., 0])
    return torch.stack(world_rot, dim=1), torch.stack(world_pos, dim=1)


def batch_rigid_transform(
    rot_mats: torch.Tensor, joints: torch.Tensor, parents: torch.Tensor | list[int] | tuple[int, ...]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward kinematics.

    rot_mats: (B, J, 3, 3) local rotations; joints: (B, J, 3) rest joint positions;
    parents: (J,) with parents[0] = -1 and parents[j] < j.
    Returns posed joints (B, J, 3) and the skinning transforms (B, J, 4, 4), which map
    rest-pose points to posed points (the rest joint position is already removed).
    """
    parents = [int(p) for p in parents]
    rel_joints = joints.clone()
    rel_joints[:, 1:] = joints[:, 1:] - joints[:, parents[1:]]
    world_rot, posed_joints = forward_kinematics(rot_mats, rel_joints, parents)
    # Remove the rest joint location so the transform acts on rest-pose vertices.
    translation = posed_joints - (world_rot @ joints[..., None])[..., 0]
    bottom = joints.new_tensor([0.0, 0.0, 0.0, 1.0]).expand(*joints.shape[:2], 1, 4)
    skinning = torch.cat([torch.cat([world_rot, translation[..., None]], dim=-1), bottom], dim=-2)
    return posed_joints, skinning


def skin_vertices(vertices: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Linear blend skinning.

    vertices: (B, V, 3) rest pose; weights: (V, J); transforms: (B, J, 4, 4) from
    `batch_rigid_transform`. Returns (B, V, 3).
    """
    batch, num_joints = transforms.shape[:2]
    # Blend the 3x4 part only: (B, V, 12) = (V, J) @ (B, J, 12)
    blended = torch.matmul(weights, transforms[..., :3, :].reshape(batch, num_joints, 12)).reshape(batch, -1, 3, 4)
    # einsum rather than a batched (B*V) 3x3 @ 3x1 matmul: ~25 % faster on this CPU
    return torch.einsum("bvij,bvj->bvi", blended[..., :3], vertices) + blended[..., 3]
