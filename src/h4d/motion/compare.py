"""Two imports of the same motion from different rigs or formats, joint by joint (`h4d motion
compare`): if the importer is right they give the same SMPL poses."""

from __future__ import annotations

import numpy as np

from h4d.body.joints import SMPL_JOINT_NAMES
from h4d.body.rotations import axis_angle_to_matrix, rotation_angle
from h4d.errors import InputError


def compare_poses(poses_a: np.ndarray, poses_b: np.ndarray, skip_root: bool = False) -> dict[str, dict[str, float]]:
    """Per SMPL joint, the median / p95 / max angle (degrees) between two clips' local
    rotations, poses (T, 72) axis-angle at the same frame rate; the clips are compared over
    their common length. skip_root leaves out the pelvis (whose heading is each clip's own)."""
    if any(np.ndim(p) != 2 or np.shape(p)[1] != 72 for p in (poses_a, poses_b)):
        raise InputError(f"poses must be (T, 72), got {tuple(np.shape(poses_a))} and {tuple(np.shape(poses_b))}")
    frames = min(len(poses_a), len(poses_b))
    if frames == 0:
        raise InputError("a clip has no frames to compare")
    a, b = (np.asarray(p, dtype=np.float64).reshape(len(p), 24, 3) for p in (poses_a, poses_b))
    diff = rotation_angle(np.swapaxes(axis_angle_to_matrix(a[:frames]), -1, -2) @ axis_angle_to_matrix(b[:frames]))
    return {
        name: {
            "median_deg": float(np.median(diff[:, j])),
            "p95_deg": float(np.percentile(diff[:, j], 95)),
            "max_deg": float(diff[:, j].max()),
        }
        for j, name in enumerate(SMPL_JOINT_NAMES)
        if not (skip_root and j == 0)
    }


def format_table(rows: dict[str, dict[str, float]]) -> str:
    lines = [f"{'SMPL joint':16s} {'median':>8s} {'p95':>8s} {'max':>8s}  (degrees)"]
    lines += [f"{name:16s} {r['median_deg']:8.2f} {r['p95_deg']:8.2f} {r['max_deg']:8.2f}" for name, r in rows.items()]
    return "\n".join(lines)
