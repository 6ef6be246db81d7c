"""Pose one identity through one window: naked and clothed meshes, canonical offsets
(with the pose-dependent clothing term) and keypoints, all translation-removed.

The naked and the clothed body share betas, pose and skinning, so both come from one
linear-blend-skinning pass (the body's own forward would repeat it): the clothed mesh
is the naked one plus the blended rotations applied to the canonical offsets. The result
equals `body(betas, pose)` and `body(betas, pose, offsets=...)` (tests/test_data_compose.py).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from h4d.body.lbs import apply_blended, batch_rigid_transform, blend_transforms
from h4d.body.rotations import axis_angle_to_matrix
from h4d.data.pose_term import PoseOffsetsFn


class BodyLike(Protocol):
    """What posing needs of a body (h4d.body.model.BodyModel provides it)."""

    faces: torch.Tensor  # (F, 3)
    fingerprint: str
    num_joints: int
    parents: tuple[int, ...]
    J_regressor: torch.Tensor  # (J, V)
    weights: torch.Tensor  # (V, J)
    posedirs: torch.Tensor  # (P, V*3)
    has_posedirs: bool
    keypoint_vertex_ids: torch.Tensor  # (21,)
    keypoint_joint_ids: list[int]  # (24,) the joints among the 45 keypoints
    segmentation: torch.Tensor  # (V,) part (joint) of each vertex
    v_template: torch.Tensor  # (V, 3)

    def full_pose(self, pose: torch.Tensor) -> torch.Tensor: ...

    @property
    def num_vertices(self) -> int: ...

    def shaped(self, betas: torch.Tensor) -> torch.Tensor: ...

    def __call__(self, betas, pose, transl=None, offsets=None): ...


def seed_for(*keys: int) -> int:
    """A well-mixed 63-bit seed from a tuple of ints (seed, epoch, index, ...)."""
    return int(np.random.SeedSequence([int(k) & 0xFFFFFFFF for k in keys]).generate_state(2, np.uint64)[0] >> 1)


@torch.no_grad()
def pose_window(
    body: BodyLike,
    pose_offsets_fn: PoseOffsetsFn,
    identity: int,
    betas: torch.Tensor,
    offsets: torch.Tensor,
    poses: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """betas (10,), offsets (V, 3) canonical, poses (T, 72) -> dict of (T, ...) tensors.

    No translation is applied: the meshes are in the frame of the input points
    (`v_posed - transl`, PROTOCOL.md); add `trans` to place them in the world.
    """
    T = poses.shape[0]
    offsets_t = pose_offsets_fn(identity, offsets, poses)  # (T, V, 3)
    if tuple(offsets_t.shape) != (T, *offsets.shape):
        raise ValueError(f"pose offsets are {tuple(offsets_t.shape)}, expected {(T, *offsets.shape)}")
    naked, clothed, keypoints = pose_naked_and_clothed(body, betas, poses, offsets_t)
    return {"vertices_naked": naked, "vertices_clothed": clothed, "offsets": offsets_t, "keypoints": keypoints}


def pose_naked_and_clothed(
    body, betas: torch.Tensor, poses: torch.Tensor, offsets_t: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One identity, T frames, one skinning pass: betas (10,), poses (T, 72), canonical
    offsets (T, V, 3) -> naked (T, V, 3), clothed (T, V, 3), keypoints (T, 45, 3).

    SMPL's forward (h4d.body.model) with the blended transforms computed once; joints
    and vertex keypoints come from the naked body, as the body model does.
    """
    T, J = poses.shape[0], body.num_joints
    v_rest = body.shaped(betas[None])  # (1, V, 3) naked canonical
    joints_rest = torch.einsum("jv,bvc->bjc", body.J_regressor, v_rest).expand(T, -1, -1)
    poses = body.full_pose(poses)  # the body's rule for a 72-d pose on a larger skeleton
    rot_mats = axis_angle_to_matrix(poses.reshape(T, J, 3))
    if body.has_posedirs:
        eye = torch.eye(3, dtype=poses.dtype, device=poses.device)
        v_rest = v_rest + ((rot_mats[:, 1:] - eye).reshape(T, -1) @ body.posedirs).reshape(T, -1, 3)
    joints, transforms = batch_rigid_transform(rot_mats, joints_rest, body.parents)
    # the body's skinning kernel on coordinate planes (h4d.body.lbs.apply_blended): the
    # clothed mesh is the naked one plus the blended rotations applied to the offsets
    blended = blend_transforms(body.weights, transforms)  # (V, 3, 4, T)
    rest = v_rest.permute(2, 1, 0)  # (3, V, 1) or (3, V, T) with pose blend shapes
    naked = apply_blended(blended, rest, translate=True)
    clothed = apply_blended(blended, offsets_t.permute(2, 1, 0), translate=False).add_(naked)
    naked, clothed = naked.permute(2, 1, 0), clothed.permute(2, 1, 0)  # (T, V, 3) views of planes
    keypoints = torch.cat([joints[:, body.keypoint_joint_ids], naked[:, body.keypoint_vertex_ids]], dim=1)
    return naked, clothed, keypoints
