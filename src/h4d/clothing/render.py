"""Quick shaded mesh renders for checking identities (matplotlib Agg, painter's algorithm).

Orthographic view along -Z of the given frame (Y up); flat Lambert shading; faces can be
coloured per vertex (e.g. clothed vs. naked)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np


def draw_mesh(ax, vertices: np.ndarray, faces: np.ndarray, vertex_colors: np.ndarray | None = None,
              yaw_deg: float = 0.0) -> None:
    """Draw one mesh on a matplotlib axis, rotated by `yaw_deg` about the vertical Y axis."""
    from matplotlib.collections import PolyCollection

    a = np.deg2rad(yaw_deg)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    v = vertices @ rot.T
    tri = v[faces]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    light = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    shade = 0.25 + 0.75 * np.abs(n @ light)  # two-sided: garments are open surfaces
    base = np.full((len(faces), 3), 0.8) if vertex_colors is None else vertex_colors[faces].mean(axis=1)
    colors = np.clip(base * shade[:, None], 0, 1)
    order = np.argsort(tri[:, :, 2].mean(axis=1))  # far to near (camera on +Z)
    ax.add_collection(PolyCollection(tri[order][:, :, :2], facecolors=colors[order], edgecolors="none"))
    used = v[np.unique(faces)]
    lo, hi = used.min(0), used.max(0)
    c, r = (lo + hi) / 2, (hi - lo)[:2].max() / 2 * 1.05
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_aspect("equal")
    ax.axis("off")


def render_grid(path: str | Path, meshes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray | None, str]],
                cols: int = 4, yaw_deg: float = 0.0, size: float = 3.0, suptitle: str | None = None) -> None:
    """Save a grid of (vertices, faces, vertex_colors, title) renders to a PNG (atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from h4d.io import atomic_path

    rows = (len(meshes) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(size * cols, size * 1.3 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (v, f, col, title) in zip(axes.ravel(), meshes):
        draw_mesh(ax, v, f, col, yaw_deg)
        ax.set_title(title, fontsize=8)
    if suptitle:
        fig.suptitle(suptitle, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
