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


def blend_transforms(weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """weights (V, J), transforms (N, J, 4, 4) -> per-vertex blended [R | t] as coordinate
    planes (V, 3, 4, N): one 2-D matmul for all N poses."""
    count, num_joints = transforms.shape[:2]
    per_joint = transforms[:, :, :3, :].permute(1, 2, 3, 0).reshape(num_joints, 12 * count)
    return (weights @ per_joint).view(weights.shape[0], 3, 4, count)


def apply_blended(blended: torch.Tensor, planes: torch.Tensor, translate: bool = True) -> torch.Tensor:
    """blended (V, 3, 4, N), points as coordinate planes (3, V, N or 1) -> R p (+ t) as (3, V, N).

    Coordinate by coordinate on (V, N) planes, written in place: far cheaper on a CPU than
    V * N tiny 3x3 matmuls, and (3, V, N) is the layout the dataset's surface sampler
    gathers from. No autograd (in-place); `skin_vertices` takes the differentiable path."""
    out = torch.empty(3, blended.shape[0], blended.shape[-1], dtype=blended.dtype, device=blended.device)
    for i in range(3):
        row = blended[:, i]  # (V, 4, N)
        plane = torch.mul(row[:, 0], planes[0], out=out[i])
        plane.addcmul_(row[:, 1], planes[1]).addcmul_(row[:, 2], planes[2])
        if translate:
            plane.add_(row[:, 3])
    return out


def skin_vertices(vertices: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Linear blend skinning, the one kernel (BodyModel, the dataset's posing, the body check).

    vertices: (B, V, 3) rest pose, or (1, V, 3) shared by every transform set; weights:
    (V, J); transforms: (B, J, 4, 4) from `batch_rigid_transform`. Returns (B, V, 3).
    Without autograd it runs on coordinate planes (`apply_blended`, a strided view comes
    back); with autograd batch-major, whose backward is several times cheaper."""
    batch, num_joints = transforms.shape[:2]
    if not (torch.is_grad_enabled() and (vertices.requires_grad or transforms.requires_grad or weights.requires_grad)):
        return apply_blended(blend_transforms(weights, transforms), vertices.permute(2, 1, 0)).permute(2, 1, 0)
    # Blend the 3x4 part only: (B, V, 12) = (V, J) @ (B, J, 12)
    blended = torch.matmul(weights, transforms[..., :3, :].reshape(batch, num_joints, 12)).reshape(batch, -1, 3, 4)
    # einsum rather than a batched (B*V) 3x3 @ 3x1 matmul: ~25 % faster on this CPU
    return torch.einsum("bvij,bvj->bvi", blended[..., :3], vertices.expand(batch, -1, -1)) + blended[..., 3]
