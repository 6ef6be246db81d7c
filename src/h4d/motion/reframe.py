"""Re-express a skeleton in other local joint frames without changing its world motion.

For joint j and a rotation Q_j, the new joint frame is G'_j = G_j Q_j: each offset is
written in its parent's new frame (o'_j = Q_parentᵀ o_j) and each local rotation becomes
R'_j = Q_parentᵀ R_j Q_j, so every joint's world position is unchanged while the
zero-rotation rest pose becomes a different (usually contorted) one. Character tools
choose such frames freely (bones along their own axis); retargeting must not care
(`h4d.motion.rest_alignment`), and this is how that is tested.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from h4d.motion.source import SourceMotion


def random_frames(num_joints: int, seed: int = 0) -> np.ndarray:
    """(J, 3, 3) uniformly random rotations."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(num_joints, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=1,
    ).reshape(num_joints, 3, 3)


def reframe(motion: SourceMotion, frames: np.ndarray, keep_reference: bool = True) -> SourceMotion:
    """The same world motion on joints re-expressed in `frames` (J, 3, 3).

    keep_reference: the reference pose is re-expressed too (the same T-pose in the new
    frames, as a kept T-pose frame would be); otherwise it becomes the new rig's
    zero-rotation pose, i.e. the rig has no T-pose."""
    frames = np.asarray(frames, dtype=np.float64)
    parent_frames = np.stack([np.eye(3) if p < 0 else frames[p] for p in motion.parents])  # (J, 3, 3)
    offsets = np.einsum("jki,jk->ji", parent_frames, motion.offsets)  # Q_parentᵀ o_j

    def local(rotations):
        return np.swapaxes(parent_frames, -1, -2) @ rotations @ frames

    reference = local(motion.reference) if keep_reference else np.broadcast_to(np.eye(3), frames.shape).copy()
    return dataclasses.replace(
        motion,
        offsets=offsets,
        rotations=local(motion.rotations),
        reference=reference,
        reference_kind=motion.reference_kind if keep_reference else "rest",
        unrepaired=None,
        glitches=[],
        notes=[*motion.notes, "re-expressed in other local joint frames"],
    )
