"""Forward kinematics for source skeletons and for SMPL-topology poses (numpy)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def forward_kinematics(
    rotations: np.ndarray, offsets: np.ndarray, parents: Sequence[int], root_translation: np.ndarray | None = None,
    needed: Sequence[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (T, J, 3, 3), offsets (J, 3) -> world rotations (T, J, 3, 3), positions (T, J, 3).

    `needed` limits the work to those joints and their ancestors (the others stay zero),
    which matters for the 165-joint MakeHuman BVH skeletons.
    """
    t, j = rotations.shape[:2]
    parents = list(parents)
    keep = np.ones(j, dtype=bool)
    if needed is not None:
        keep[:] = False
        for k in needed:
            while k >= 0 and not keep[k]:
                keep[k] = True
                k = parents[k]
    world_rot = np.zeros_like(rotations)
    world_pos = np.zeros((t, j, 3), dtype=rotations.dtype)
    for k in range(j):
        if not keep[k]:
            continue
        p = parents[k]
        if p < 0:
            world_rot[:, k] = rotations[:, k]
            world_pos[:, k] = offsets[k] if root_translation is None else root_translation + offsets[k]
        else:
            world_rot[:, k] = world_rot[:, p] @ rotations[:, k]
            world_pos[:, k] = world_pos[:, p] + world_rot[:, p] @ offsets[k]
    return world_rot, world_pos


def smpl_forward_kinematics(
    pose_rotations: np.ndarray, rest_joints: np.ndarray, parents: Sequence[int], trans: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """SMPL joints: local rotations (T, 24, 3, 3), rest joints (24, 3), trans (T, 3) ->
    world rotations (T, 24, 3, 3) and posed joints (T, 24, 3), translation added as SMPL does."""
    offsets = rest_joints.copy()
    for k, p in enumerate(parents):
        if p >= 0:
            offsets[k] = rest_joints[k] - rest_joints[p]
    return forward_kinematics(pose_rotations, offsets, parents, trans)
