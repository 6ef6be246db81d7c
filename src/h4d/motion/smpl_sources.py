"""Readers for motion that is already SMPL: AMASS `.npz` and CAPE sequence folders.

Poses pass through retargeting unchanged (only AMASS's Z-up world is turned Y-up).
SMPL-H poses (AMASS, 156 values) keep their 22 body joints; SMPL's two hand joints,
which SMPL-H replaces by fingers, are set to identity.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.errors import InputError
from h4d.io import load_npz
from h4d.body.rotations import axis_angle_to_matrix, axis_rotation
from h4d.motion.source import MAX_TRANSLATION_M, SourceMotion

CAPE_DEFAULT_FPS = 60.0
# AMASS is Z up (Y forward); SMPL is Y up: x' = x, y' = z, z' = -y.
Z_UP_TO_Y_UP = axis_rotation("x", np.array(-np.pi / 2))


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    return load_npz(path, "motion .npz")


# SMPL (24 joints), SMPL-H (52) and SMPL-X (55) axis-angle widths; the first 22 joints are shared
POSE_WIDTHS = (72, 156, 165)


def _smpl_pose_matrices(poses: np.ndarray, path: Path) -> np.ndarray:
    if (
        not isinstance(poses, np.ndarray)
        or poses.ndim != 2
        or poses.shape[1] not in POSE_WIDTHS
        or not np.issubdtype(poses.dtype, np.number)
    ):
        shape = getattr(poses, "shape", type(poses).__name__)
        raise InputError(
            f"'poses' must be (T, 72) SMPL, (T, 156) SMPL-H or (T, 165) SMPL-X axis-angle numbers, got {shape}", path
        )
    if poses.shape[0] == 0:
        raise InputError("no frames", path)
    body = np.zeros((poses.shape[0], 24, 3))
    joints = 24 if poses.shape[1] == 72 else 22
    body[:, :joints] = poses[:, : joints * 3].reshape(-1, joints, 3)
    return axis_angle_to_matrix(body)


def _smpl_motion(
    rotations: np.ndarray, trans: np.ndarray, fps: float, path: Path, kind: str, notes: list[str]
) -> SourceMotion:
    return SourceMotion(
        joint_names=list(SMPL_JOINT_NAMES),
        parents=np.array(SMPL_PARENTS),
        offsets=np.zeros((24, 3)),
        rotations=rotations,
        root_translation=trans,
        fps=fps,
        path=path,
        smpl_native=True,
        kind=kind,
        notes=notes,
    )


def read_amass(path: str | Path, pelvis: np.ndarray | None = None, fps: float | None = None) -> SourceMotion:
    """AMASS `.npz` (poses, trans, mocap_framerate; betas ignored) -> SMPL-native motion, Y up.

    `pelvis` (3,): the target body's rest pelvis. SMPL rotates the body about the pelvis, so
    turning the world Y-up moves the translation by R p - p; AMASS's own pelvis would need
    its SMPL model, the target's is the stand-in (zero when not given).
    """
    path = Path(path)
    data = _load_npz(path)
    for key in ("poses", "trans"):
        if key not in data:
            raise InputError(f"missing key {key!r} (AMASS needs poses, trans, mocap_framerate)", path)
    for key in ("poses", "trans"):
        if not np.issubdtype(data[key].dtype, np.number):
            raise InputError(f"'{key}' must hold numbers, got {data[key].dtype} of shape {data[key].shape}", path)
    poses = np.asarray(data["poses"], dtype=np.float64)
    trans = np.asarray(data["trans"], dtype=np.float64)
    if fps is None:
        if "mocap_framerate" not in data:
            raise InputError("missing key 'mocap_framerate' (pass fps to override)", path)
        rate = np.asarray(data["mocap_framerate"])
        if rate.size != 1 or not np.issubdtype(rate.dtype, np.number):
            raise InputError(f"'mocap_framerate' must be one number, got {rate.dtype} of shape {rate.shape}", path)
        fps = float(rate.reshape(-1)[0])
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"frame rate must be a positive number, got {fps}", path)
    if not np.all(np.isfinite(poses)) or not np.all(np.isfinite(trans)):
        raise InputError("poses or trans contain NaN or infinite values", path)
    if trans.shape != (poses.shape[0], 3):
        raise InputError(f"'trans' must be ({poses.shape[0]}, 3), got {trans.shape}", path)
    rotations = _smpl_pose_matrices(poses, path)  # (checks the pose width first)
    check_pose_magnitudes(poses, trans, path)
    rotations[:, 0] = Z_UP_TO_Y_UP @ rotations[:, 0]
    p = np.zeros(3) if pelvis is None else np.asarray(pelvis, dtype=np.float64)
    trans_y = (trans + p) @ Z_UP_TO_Y_UP.T - p
    notes = [f"AMASS {poses.shape[1]}-d poses, Z up turned Y up", f"{fps:g} fps"]
    return _smpl_motion(rotations, trans_y, fps, path, "amass", notes)


MAX_ROTATION_RAD = 10 * np.pi  # unwrapped angles beyond pi occur in real files; 1e30 rad does not


def check_pose_magnitudes(poses: np.ndarray, trans: np.ndarray, path: Path) -> None:
    """Axis-angle poses (F, 3J) and translations (F, 3) of sizes a capture can have."""
    angles = np.linalg.norm(poses.reshape(len(poses), -1, 3), axis=-1)
    if angles.size and angles.max() > MAX_ROTATION_RAD:
        frame, joint = np.unravel_index(int(angles.argmax()), angles.shape)
        raise InputError(
            f"frame {frame}, joint {joint}: a rotation of {angles.max():.3g} rad (at most "
            f"{MAX_ROTATION_RAD:.3g}): not axis-angle radians",
            path,
        )
    if trans.size and np.abs(trans).max() > MAX_TRANSLATION_M:
        frame = int(np.abs(trans).max(axis=1).argmax())
        raise InputError(
            f"frame {frame}: a translation of {np.abs(trans).max():.3g} m (at most "
            f"{MAX_TRANSLATION_M:g} m): not metres",
            path,
        )


def read_cape(folder: str | Path, fps: float = CAPE_DEFAULT_FPS) -> SourceMotion:
    """CAPE sequence folder (one `.npz` per frame with pose (72,), transl (3,), v_posed,
    v_cano; Y up), frames in file-name order -> SMPL-native motion."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("CAPE sequence must be a folder of per-frame .npz files", folder)
    files = sorted(folder.glob("*.npz"))
    if not files:
        raise InputError("no .npz frames in the folder", folder)
    poses, trans = [], []
    for f in files:
        data = _load_npz(f)
        for key in ("pose", "transl"):
            if key not in data:
                raise InputError(f"missing key {key!r} (CAPE frames need pose, transl, v_posed, v_cano)", f)
        pose = np.asarray(data["pose"], dtype=np.float64).reshape(-1)
        tr = np.asarray(data["transl"], dtype=np.float64).reshape(-1)
        if pose.shape != (72,) or tr.shape != (3,):
            raise InputError(f"pose must have 72 values and transl 3, got {pose.shape} and {tr.shape}", f)
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(tr))):
            raise InputError("pose or transl contain NaN or infinite values", f)
        check_pose_magnitudes(pose[None], tr[None], f)
        poses.append(pose)
        trans.append(tr)
    rotations = _smpl_pose_matrices(np.array(poses), folder)
    return _smpl_motion(rotations, np.array(trans), fps, folder, "cape", [f"CAPE, {len(files)} frames, {fps:g} fps"])
