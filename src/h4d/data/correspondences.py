"""Per-point training targets for part-based encoders: which body part each sampled point
lies on and where it sits on the canonical (template, T-pose) body.

A point drawn from a face of the clothed mesh (body topology) takes the part of the face
corner it is closest to (the largest barycentric weight) and the barycentric blend of the
three corners' template positions. Both are independent of the identity and the pose, so
they are the same under the yaw augmentation.
"""

from __future__ import annotations

import torch

from h4d.geometry.sampling import SurfaceSamples


def pose_part_ids(
    segmentation: torch.Tensor, parents: tuple[int, ...] | list[int], pose_joints: list[int]
) -> torch.Tensor:
    """Per-vertex part ids (V,) of the body's own skeleton -> ids of the pose's joints, where
    `pose_joints[k]` is the body joint that pose joint k drives (SMPL: 0..23; SMPL-H: its
    first 22 and the index-finger roots for the hands, `BodyModel.keypoint_joint_ids`).
    A body joint outside them counts as its nearest ancestor among them (a finger as its
    hand, or its wrist)."""
    index = {joint: k for k, joint in enumerate(pose_joints)}
    mapping = []
    for joint in range(len(parents)):
        target = joint
        while target not in index:
            target = parents[target]
            if target < 0:
                raise ValueError(f"body joint {joint} has no ancestor among the pose's joints {list(pose_joints)}")
        mapping.append(index[target])
    return torch.as_tensor(mapping, dtype=torch.long)[segmentation.long()]


def point_correspondences(
    samples: SurfaceSamples,  # points (T, N, 3), face_ids (T, N), barycentrics (T, N, 3)
    faces: torch.Tensor,  # (F, 3)
    part_ids: torch.Tensor,  # (V,) from pose_part_ids
    template: torch.Tensor,  # (V, 3) canonical body
) -> tuple[torch.Tensor, torch.Tensor]:
    """-> part of every point (T, N) long, its canonical position (T, N, 3)."""
    corners = faces.long()[samples.face_ids]  # (T, N, 3)
    nearest = corners.gather(-1, samples.barycentrics.argmax(-1, keepdim=True))[..., 0]
    canonical = (template[corners] * samples.barycentrics[..., None].to(template.dtype)).sum(-2)
    return part_ids[nearest], canonical
