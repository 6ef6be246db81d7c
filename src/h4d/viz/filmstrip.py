"""`filmstrip`: rows of panels (points or meshes) over frames, saved atomically as PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from h4d.io import atomic_path
from h4d.viz.render import content_bounds, draw_mesh, draw_points

# a panel: ("points", (N,3)), ("mesh", (V,3), (F,3)) or ("mesh", (V,3), (F,3), face colours (F,3))
Panel = tuple


def filmstrip(
    rows: Sequence[Sequence[Panel]],
    out: str | Path,
    row_titles: Sequence[str] = (),
    col_titles: Sequence[str] = (),
    panel_size: float = 2.0,
    dpi: int = 100,
    shared_view: bool = True,
    yaw_deg: float = 0.0,
) -> Path:
    """Render `rows` (each a list of panels, one per frame) into one PNG. With
    `shared_view` every panel uses the same square view (motion and size stay visible);
    `yaw_deg` turns everything about the vertical axis before the front (+Z) view."""
    n_rows, n_cols = len(rows), max(len(r) for r in rows)
    bounds = content_bounds([p[1] for row in rows for p in row], yaw_deg) if shared_view else None
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(panel_size * n_cols, panel_size * n_rows), squeeze=False)
    for r, row in enumerate(rows):
        for c in range(n_cols):
            ax = axes[r, c]
            ax.axis("off")
            if c >= len(row):
                continue
            kind, *data = row[c]
            if kind == "points":
                draw_points(ax, np.asarray(data[0]), bounds=bounds, yaw_deg=yaw_deg)
            elif kind == "mesh":
                colors = np.asarray(data[2]) if len(data) > 2 else None
                draw_mesh(
                    ax, np.asarray(data[0]), np.asarray(data[1]), face_colors=colors, bounds=bounds, yaw_deg=yaw_deg
                )
            else:
                raise ValueError(f"unknown panel kind {kind!r}")
            if r == 0 and c < len(col_titles):
                ax.set_title(col_titles[c], fontsize=8)
        if r < len(row_titles):
            axes[r, 0].text(
                -0.05,
                0.5,
                row_titles[r],
                transform=axes[r, 0].transAxes,
                rotation=90,
                ha="right",
                va="center",
                fontsize=9,
            )
    fig.subplots_adjust(left=0.04, right=1, bottom=0, top=0.93, wspace=0.02, hspace=0.02)
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
    return out
