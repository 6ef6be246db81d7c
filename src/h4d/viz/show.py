"""`h4d data show`: a window's points, naked and clothed meshes over evenly spaced frames."""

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


def show_window(root: Path, split: str, index: int, out: Path, n_frames: int = 6, dataset=None,
                yaw_deg: float | None = None) -> Path:
    """yaw_deg None: view the body from the front of its frame-0 heading."""
    from h4d.data.dataset import Open4DDataset
    from h4d.errors import InputError

    ds = dataset or Open4DDataset(root, split)
    if not 0 <= index < len(ds):
        raise InputError(f"window {index} out of range: split '{split}' has {len(ds)} windows", root)
    item = ds[index]
    frames = np.linspace(0, item["points"].shape[0] - 1, n_frames).round().astype(int)
    faces = ds.body.faces.numpy()
    rows = [
        [("points", item["points"][t].numpy()) for t in frames],
        [("mesh", item["vertices_naked"][t].numpy(), faces) for t in frames],
        [("mesh", item["vertices_clothed"][t].numpy(), faces, cloth_colors(item["offsets"][t].numpy(), faces))
         for t in frames],
    ]
    title = f"{split} #{index}: {item['clip_name']}@{item['start']}, {item['identity_name']}"
    cols = [f"t={t}" for t in frames]
    cols[0] = f"{title}\nt={frames[0]}"
    yaw = facing_yaw(item["poses"][0, :3].numpy()) if yaw_deg is None else float(yaw_deg)
    return filmstrip(rows, out, row_titles=["points", "naked", "clothed"], col_titles=cols, yaw_deg=yaw)


def cloth_colors(offsets: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) canonical offsets -> (F, 3) colours: cloth where the mean offset of a face's
    vertices exceeds CLOTH_MM, skin elsewhere."""
    thickness = np.linalg.norm(offsets, axis=1)[faces].mean(1)
    return np.where((thickness > CLOTH_MM / 1000)[:, None], np.asarray(CLOTH), np.asarray(SKIN))
