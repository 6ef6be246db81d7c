"""An imported motion clip on a body, as a filmstrip (`h4d motion show`): front and side view
over evenly spaced frames, the camera following the body (not shrinking to fit the path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from h4d.body.rotations import axis_rotation
from h4d.errors import InputError
from h4d.io import load_npz
from h4d.viz.filmstrip import filmstrip
from h4d.viz.show import facing_yaw


def load_clip_arrays(path: str | Path) -> tuple[np.ndarray, np.ndarray, float]:
    """poses (T, 72), trans (T, 3), fps of a clip .npz written by `h4d motion import`."""
    data = load_npz(path, "motion clip", keys=("poses", "trans"))
    poses, trans = np.asarray(data["poses"], np.float64), np.asarray(data["trans"], np.float64)
    if poses.ndim != 2 or poses.shape[1] != 72 or trans.shape != (poses.shape[0], 3) or len(poses) == 0:
        raise InputError(
            f"clip needs poses (T, 72) and trans (T, 3) with T > 0, got {poses.shape} and {trans.shape}", path
        )
    if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(trans))):
        raise InputError("clip poses or trans contain NaN or infinite values", path)
    fps = float(data["fps"]) if "fps" in data else 30.0
    return poses, trans, fps


def pose_clip(body, poses: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """`body` at mean shape posed with poses (T, 72) and translation (T, 3) -> vertices (T, V, 3)."""
    with torch.no_grad():
        return body(
            torch.zeros(len(poses), body.num_betas),
            torch.as_tensor(poses, dtype=torch.float32),
            torch.as_tensor(trans, dtype=torch.float32),
        ).vertices.numpy()


def clip_filmstrip(path: str | Path, out: str | Path, body, n_frames: int = 8) -> Path:
    """Pose `body` (mean shape) with the clip at `path` and render `n_frames` of it."""
    if n_frames < 1:
        raise InputError(f"--frames must be at least 1, got {n_frames}")
    poses, trans, fps = load_clip_arrays(path)
    frames = np.unique(np.linspace(0, len(poses) - 1, n_frames).round().astype(int))
    vertices = pose_clip(body, poses[frames], trans[frames])
    # follow the body: take out each frame's horizontal root position, keep heights
    vertices = vertices - (trans[frames] * np.array([1.0, 0.0, 1.0]))[:, None, :]
    faces = body.faces.numpy() if isinstance(body.faces, torch.Tensor) else np.asarray(body.faces)
    yaw = np.radians(facing_yaw(poses[0, :3]))
    views = [vertices @ axis_rotation("y", yaw + turn).T for turn in (0.0, np.pi / 2)]  # front, side
    rows = [[("mesh", v, faces) for v in view] for view in views]
    return filmstrip(rows, out, row_titles=["front", "side"], col_titles=[f"{t / fps:.2f} s" for t in frames])
