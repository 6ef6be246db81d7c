"""Forward kinematics for source skeletons and SMPL-topology poses, on numpy arrays: a
wrapper over the one implementation, h4d.body.lbs.forward_kinematics."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from h4d.body.lbs import forward_kinematics as _forward_kinematics


def forward_kinematics(
    rotations: np.ndarray,
    offsets: np.ndarray,
    parents: Sequence[int],
    root_translation: np.ndarray | None = None,
    needed: Sequence[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (T, J, 3, 3), offsets (J, 3) -> world rotations (T, J, 3, 3), positions (T, J, 3).

    `needed` limits the work to those joints and their ancestors (the others stay zero)."""
    as_t = lambda a: torch.from_numpy(np.ascontiguousarray(a, dtype=np.float64))  # noqa: E731
    world_rot, world_pos = _forward_kinematics(
        as_t(rotations),
        as_t(offsets)[None],
        list(parents),
        None if root_translation is None else as_t(root_translation).expand(rotations.shape[0], 3),
        None if needed is None else list(needed),
    )
    dtype = rotations.dtype if np.issubdtype(rotations.dtype, np.floating) else np.float64
    return world_rot.numpy().astype(dtype, copy=False), world_pos.numpy().astype(dtype, copy=False)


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
