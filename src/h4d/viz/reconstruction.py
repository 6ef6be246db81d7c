"""A 4D reconstruction as a filmstrip: input points, ground truth, and the decoded clothed
and naked bodies of one window. Arrays in, PNG out (h4d.eval.recovery.reconstruct_window
runs the model; the CLI wires the two)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.viz.filmstrip import filmstrip
from h4d.viz.show import cloth_colors, facing_yaw


def reconstruction_filmstrip(
    item: dict, predicted: dict, faces: np.ndarray, out_png: Path, title: str = "", n_frames: int = 6
) -> Path:
    """item: the window's `points` (T, N, 3), `vertices_clothed` / `offsets` (T, V, 3) and
    `poses` (T, 72); predicted: `vertices_clothed`, `vertices_naked`, `offsets` (T, V, 3; the
    offsets may be None). Viewed from the front of the input's frame-0 heading."""
    item = {k: np.asarray(item[k]) for k in ("points", "vertices_clothed", "offsets", "poses")}
    faces = np.asarray(faces)
    clothed, naked = np.asarray(predicted["vertices_clothed"]), np.asarray(predicted["vertices_naked"])
    offsets = predicted.get("offsets")
    offsets = np.zeros_like(item["offsets"]) if offsets is None else np.asarray(offsets)
    frames = np.linspace(0, item["points"].shape[0] - 1, n_frames).round().astype(int)
    rows = [
        [("points", item["points"][t]) for t in frames],
        [("mesh", item["vertices_clothed"][t], faces, cloth_colors(item["offsets"][t], faces)) for t in frames],
        [("mesh", clothed[t], faces, cloth_colors(offsets[t], faces)) for t in frames],
        [("mesh", naked[t], faces) for t in frames],
    ]
    cols = [f"t={t}" for t in frames]
    if title:
        cols[0] = f"{title}\nt={frames[0]}"
    return filmstrip(
        rows,
        out_png,
        row_titles=["input points", "ground truth", "H4D clothed", "H4D naked"],
        col_titles=cols,
        yaw_deg=facing_yaw(item["poses"][0, :3]),
    )
