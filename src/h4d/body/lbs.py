"""Rotations and linear blend skinning (SMPL's formulation), batched and differentiable.

Every function works in float32 or float64, on any device, and broadcasts over leading
batch dimensions.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: (..., 3) axis-angle -> (..., 3, 3) rotation matrices.

    Uses a Taylor expansion near zero so the gradient at the identity is exact (SMPL's
    own code adds 1e-8 to the angle, which biases small rotations).
    """
    theta2 = (axis_angle * axis_angle).sum(-1, keepdim=True)  # (..., 1)
    small = theta2 < 1e-12
    theta2_safe = torch.where(small, torch.ones_like(theta2), theta2)
    theta = theta2_safe.sqrt()
    # sin(t)/t and (1-cos(t))/t^2, with series near 0.
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / theta2_safe)
    x, y, z = axis_angle.unbind(-1)
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*axis_angle.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device)
    return eye + a[..., None] * skew + b[..., None] * (skew @ skew)


def rotation_6d_to_matrix(rot6d: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3): Zhou et al.'s continuous representation (CVPR 2019).

    The two 3-vectors are the first two columns before Gram-Schmidt; the third is their
    cross product. Every rotation has a neighbourhood of 6D values, unlike axis-angle at pi.
    """
    a1, a2 = rot6d[..., :3], rot6d[..., 3:]
    b1 = F.normalize(a1, dim=-1)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_axis_angle(matrix: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle with angle in [0, pi].

    Goes through unit quaternions, which is stable for every angle including pi.
    """
    return quaternion_to_axis_angle(matrix_to_quaternion(matrix))


def matrix_to_quaternion(matrix: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 4) unit quaternions (w, x, y, z) with w >= 0."""
    m = matrix
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Four candidate solutions; pick per element the one with the largest denominator.
    q_abs = torch.sqrt(
        torch.clamp(
            torch.stack(
                [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], dim=-1
            ),
            min=1e-12,  # not 0: sqrt's gradient at 0 is infinite (NaN through the unused candidates)
        )
    )
    r21_12 = m[..., 2, 1] - m[..., 1, 2]
    r02_20 = m[..., 0, 2] - m[..., 2, 0]
    r10_01 = m[..., 1, 0] - m[..., 0, 1]
    r10p01 = m[..., 1, 0] + m[..., 0, 1]
    r02p20 = m[..., 0, 2] + m[..., 2, 0]
    r21p12 = m[..., 2, 1] + m[..., 1, 2]
    candidates = torch.stack(
        [
            torch.stack([q_abs[..., 0] ** 2, r21_12, r02_20, r10_01], dim=-1),
            torch.stack([r21_12, q_abs[..., 1] ** 2, r10p01, r02p20], dim=-1),
            torch.stack([r02_20, r10p01, q_abs[..., 2] ** 2, r21p12], dim=-1),
            torch.stack([r10_01, r02p20, r21p12, q_abs[..., 3] ** 2], dim=-1),
        ],
        dim=-2,
    )
    candidates = candidates / (2.0 * q_abs.clamp(min=0.1)[..., None])
    best = q_abs.argmax(dim=-1)
    quat = torch.gather(candidates, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    quat = F.normalize(quat, dim=-1)
    return torch.where(quat[..., :1] < 0, -quat, quat)


def quaternion_to_axis_angle(quat: torch.Tensor) -> torch.Tensor:
    """(..., 4) quaternions (w, x, y, z) -> (..., 3) axis-angle."""
    quat = torch.where(quat[..., :1] < 0, -quat, quat)
    xyz = quat[..., 1:]
    sin_half = xyz.norm(dim=-1, keepdim=True)
    half = torch.atan2(sin_half, quat[..., :1])
    small = sin_half < 1e-6
    # angle/sin(angle/2) -> 2 as the angle -> 0
    scale = torch.where(small, 2.0 + (half * half) / 3.0, 2.0 * half / torch.where(small, torch.ones_like(sin_half), sin_half))
    return xyz * scale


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
