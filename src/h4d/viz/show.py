"""`h4d data show`: a window's points, naked and clothed meshes over evenly spaced frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.viz.filmstrip import filmstrip
from h4d.viz.render import CLOTH, SKIN

CLOTH_MM = 2.0  # faces whose vertices sit this far out of the naked body are drawn as cloth


def show_window(root: Path, split: str, index: int, out: Path, n_frames: int = 6, dataset=None) -> Path:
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
    return filmstrip(rows, out, row_titles=["points", "naked", "clothed"], col_titles=cols)


def cloth_colors(offsets: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) canonical offsets -> (F, 3) colours: cloth where the mean offset of a face's
    vertices exceeds CLOTH_MM, skin elsewhere."""
    thickness = np.linalg.norm(offsets, axis=1)[faces].mean(1)
    return np.where((thickness > CLOTH_MM / 1000)[:, None], np.asarray(CLOTH), np.asarray(SKIN))
