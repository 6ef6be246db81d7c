"""A reconstructed user sequence as a filmstrip: the input points and the decoded clothed
and naked bodies at evenly spaced frames (arrays in, PNG out)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.viz.filmstrip import filmstrip
from h4d.viz.show import facing_yaw


def sequence_filmstrip(
    points: list,
    clothed: np.ndarray,
    naked: np.ndarray,
    faces: np.ndarray,
    root_pose: np.ndarray,
    out_png: Path,
    title: str = "",
    n_frames: int = 6,
) -> Path:
    """points: T arrays (N_t, 3) or None (unobserved); clothed / naked (T, V, 3); the view
    faces the frame-0 root orientation `root_pose` (3,)."""
    frames = np.unique(np.linspace(0, len(clothed) - 1, min(n_frames, len(clothed))).round().astype(int))
    empty = np.zeros((1, 3))
    rows = [
        [("points", points[t] if points[t] is not None else empty) for t in frames],
        [("mesh", clothed[t], faces) for t in frames],
        [("mesh", naked[t], faces) for t in frames],
    ]
    cols = [f"t={t}" + ("" if points[t] is not None else " (unobserved)") for t in frames]
    if title:
        cols[0] = f"{title}\n{cols[0]}"
    return filmstrip(
        rows,
        out_png,
        row_titles=["input points", "H4D clothed", "H4D naked"],
        col_titles=cols,
        yaw_deg=facing_yaw(np.asarray(root_pose)),
    )
