"""SMPL-format parameters as AMASS names and lays them out, for other SMPL tools.

    write_amass_npz(path, poses (T, 72), trans (T, 3), betas (10,), fps)

AMASS is Z up (h4d is Y up, like SMPL's model files): the root rotation is turned by +90°
about X, and since SMPL rotates the body about its pelvis p (not the origin) the
translation becomes R (t + p) - p, with p the body's rest pelvis for these betas (what
`h4d.motion.smpl_sources.read_amass` undoes on import). `poses` is written 156 wide (SMPL-H:
the 22 body joints, then 30 zero hand joints; SMPL's two hand joints 22-23 are dropped,
as SMPL-H has fingers there), `betas` 16 wide (zero padded), `gender` "neutral".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.body.rotations import axis_angle_to_matrix, axis_rotation, matrix_to_axis_angle
from h4d.errors import InputError
from h4d.io import save_npz_atomic

Y_UP_TO_Z_UP = axis_rotation("x", np.array(np.pi / 2))


def write_amass_npz(
    path: str | Path,
    poses: np.ndarray,
    trans: np.ndarray,
    betas: np.ndarray,
    fps: float,
    pelvis: np.ndarray | None = None,
) -> Path:
    poses, trans, betas = (np.asarray(a, np.float64) for a in (poses, trans, betas))
    if poses.ndim != 2 or poses.shape[1] != 72 or trans.shape != (len(poses), 3):
        raise InputError(f"AMASS export needs poses (T, 72) and trans (T, 3), got {poses.shape} and {trans.shape}")
    if not (np.isfinite(poses).all() and np.isfinite(trans).all() and np.isfinite(betas).all()) or not fps > 0:
        raise InputError("AMASS export: poses, trans, betas must be finite and fps positive")
    root = axis_angle_to_matrix(poses[:, :3])
    out = np.zeros((len(poses), 156))
    out[:, :3] = matrix_to_axis_angle(Y_UP_TO_Z_UP @ root)
    out[:, 3:66] = poses[:, 3:66]  # body joints 1..21
    p = np.zeros(3) if pelvis is None else np.asarray(pelvis, np.float64)
    trans_z = (trans + p) @ Y_UP_TO_Z_UP.T - p
    padded = np.zeros(16)
    padded[: min(16, betas.size)] = betas.reshape(-1)[:16]
    path = Path(path)
    save_npz_atomic(
        path,
        poses=out,
        trans=trans_z,
        betas=padded,
        mocap_framerate=np.float64(fps),
        gender=np.array("neutral"),
        compressed=False,
    )
    return path
