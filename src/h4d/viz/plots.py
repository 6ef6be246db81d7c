"""Error pictures of the report: per-frame error curves and per-vertex error heat maps.
Arrays in, PNG out (written atomically)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from h4d.io import atomic_path
from h4d.viz.render import draw_mesh


def _save(fig, out: str | Path) -> Path:
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    return out


def per_frame_errors(
    curves: dict[str, np.ndarray],
    out: str | Path,
    title: str = "",
    unobserved: np.ndarray | None = None,
    ylabel: str = "error (mm)",
) -> Path:
    """One line per curve (T,) over frames; `unobserved` (T,) bool shades the frames the
    method did not see (completion, prediction)."""
    fig, ax = plt.subplots(figsize=(6.4, 2.6))
    frames = None
    for label, values in curves.items():
        values = np.asarray(values, np.float64)
        frames = np.arange(len(values))
        ax.plot(frames, values, marker=".", label=label)
    if unobserved is not None and frames is not None:
        for t in np.flatnonzero(np.asarray(unobserved)):
            ax.axvspan(t - 0.5, t + 0.5, color="#f2c14e", alpha=0.25, lw=0)
        ax.plot([], [], color="#f2c14e", alpha=0.5, lw=6, label="not observed")
    ax.set_xlabel("frame")
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, out)


def vertex_error_map(
    vertices: np.ndarray,
    faces: np.ndarray,
    errors_m: np.ndarray,
    out: str | Path,
    yaw_deg: float = 0.0,
    title: str = "",
    top_mm: float | None = None,
) -> Path:
    """The mesh (V, 3) from the front and the side, each face coloured by its vertices' mean
    error (V,) in metres; colour bar in mm up to `top_mm` (default: the 99th percentile)."""
    errors_mm = np.asarray(errors_m, np.float64) * 1000.0
    top = float(top_mm or np.percentile(errors_mm, 99) or 1.0)
    cmap = plt.get_cmap("turbo")
    face_colours = cmap(np.clip(errors_mm[np.asarray(faces)].mean(1) / top, 0, 1))[:, :3]
    fig, axes = plt.subplots(1, 2, figsize=(5.2, 4.0))
    for ax, turn in zip(axes, (0.0, 90.0)):
        ax.axis("off")
        draw_mesh(ax, vertices, faces, face_colors=face_colours, yaw_deg=yaw_deg + turn)
    mappable = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, top))
    fig.colorbar(mappable, ax=axes, fraction=0.05, label="vertex error (mm)")
    if title:
        fig.suptitle(title, fontsize=9)
    return _save(fig, out)
