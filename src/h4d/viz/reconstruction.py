"""A trained model's 4D reconstruction of one window, as a filmstrip and 3D exports:
input points, ground truth, and the decoded clothed and naked bodies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from h4d.viz.filmstrip import filmstrip
from h4d.viz.show import cloth_colors, facing_yaw


@torch.no_grad()
def show_reconstruction(model, stage: int, dataset, index: int, out_png: Path, export_dir: Path | None = None,
                        n_frames: int = 6) -> dict:
    """Encode window `index` of `dataset`, decode it, render and (optionally) export every
    frame's predicted clothed mesh as OBJ plus the input points as PLY. Returns paths and
    the window's PVE / MPJPE (mm)."""
    from h4d.train.metrics import mpjpe_mm, pve_mm
    from h4d.viz.export import export_mesh, export_points

    item = dataset[index]
    points = item["points"][None]
    decoded = model.decode(model.encode(points), stage=stage)
    faces = model.body.faces.numpy()
    clothed = decoded.vertices_clothed if decoded.vertices_clothed is not None else decoded.vertices_naked
    frames = np.linspace(0, points.shape[1] - 1, n_frames).round().astype(int)
    pred_offsets = decoded.offsets[0] if decoded.offsets is not None else torch.zeros_like(item["offsets"])
    rows = [
        [("points", item["points"][t].numpy()) for t in frames],
        [("mesh", item["vertices_clothed"][t].numpy(), faces, cloth_colors(item["offsets"][t].numpy(), faces)) for t in frames],
        [("mesh", clothed[0, t].numpy(), faces, cloth_colors(pred_offsets[t].numpy(), faces)) for t in frames],
        [("mesh", decoded.vertices_naked[0, t].numpy(), faces) for t in frames],
    ]
    pve = float(pve_mm(decoded.vertices_naked, item["vertices_naked"][None]))
    mpjpe = float(mpjpe_mm(decoded.keypoints, item["keypoints"][None]))
    cols = [f"t={t}" for t in frames]
    cols[0] = f"{dataset.split} #{index} {item['clip_name']}: PVE {pve:.0f} mm, MPJPE {mpjpe:.0f} mm\nt={frames[0]}"
    yaw = facing_yaw(item["poses"][0, :3].numpy())
    filmstrip(rows, out_png, row_titles=["input points", "ground truth", "H4D clothed", "H4D naked"],
              col_titles=cols, yaw_deg=yaw)
    result = {"png": str(out_png), "pve_mm": pve, "mpjpe_mm": mpjpe}
    if export_dir is not None:
        export_dir = Path(export_dir)
        for t in range(points.shape[1]):
            export_mesh(export_dir / f"clothed_{t:02d}.obj", clothed[0, t].numpy(), faces)
            export_points(export_dir / f"points_{t:02d}.ply", item["points"][t].numpy())
        result["exports"] = str(export_dir)
    return result
