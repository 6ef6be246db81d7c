"""A dataset window's points, naked and clothed meshes over evenly spaced frames (`h4d data
show`). Takes the window's arrays; loading it is the caller's job (viz never reads a dataset)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.viz.filmstrip import filmstrip
from h4d.viz.render import CLOTH, SKIN

CLOTH_MM = 2.0  # faces whose vertices sit this far out of the naked body are drawn as cloth


def facing_yaw(global_orient: np.ndarray) -> float:
    """Yaw (degrees) that turns a body with root axis-angle `global_orient` (3,) to face
    the +Z camera: its forward direction R (0, 0, 1), projected on the floor, goes to +Z."""
    from scipy.spatial.transform import Rotation

    forward = Rotation.from_rotvec(np.asarray(global_orient, np.float64)).apply([0.0, 0.0, 1.0])
    return -float(np.degrees(np.arctan2(forward[0], forward[2])))


def window_filmstrip(
    item: dict, faces: np.ndarray, out: Path, title: str = "", n_frames: int = 6, yaw_deg: float | None = None
) -> Path:
    """item: a window's `points` (T, N, 3), `vertices_naked` / `vertices_clothed` / `offsets`
    (T, V, 3) and `poses` (T, 72), as tensors or arrays; faces (F, 3). yaw_deg None: view the
    body from the front of its frame-0 heading."""
    item = {k: np.asarray(item[k]) for k in ("points", "vertices_naked", "vertices_clothed", "offsets", "poses")}
    frames = np.linspace(0, item["points"].shape[0] - 1, n_frames).round().astype(int)
    faces = np.asarray(faces)
    rows = [
        [("points", item["points"][t]) for t in frames],
        [("mesh", item["vertices_naked"][t], faces) for t in frames],
        [("mesh", item["vertices_clothed"][t], faces, cloth_colors(item["offsets"][t], faces)) for t in frames],
    ]
    cols = [f"t={t}" for t in frames]
    cols[0] = f"{title}\nt={frames[0]}" if title else cols[0]
    yaw = facing_yaw(item["poses"][0, :3]) if yaw_deg is None else float(yaw_deg)
    return filmstrip(rows, out, row_titles=["points", "naked", "clothed"], col_titles=cols, yaw_deg=yaw)


def cloth_colors(offsets: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) canonical offsets -> (F, 3) colours: cloth where the mean offset of a face's
    vertices exceeds CLOTH_MM, skin elsewhere."""
    thickness = np.linalg.norm(offsets, axis=1)[faces].mean(1)
    return np.where((thickness > CLOTH_MM / 1000)[:, None], np.asarray(CLOTH), np.asarray(SKIN))
