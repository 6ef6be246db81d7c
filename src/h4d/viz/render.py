"""Orthographic matplotlib drawing: flat-shaded meshes (painter's order, back faces culled)
and depth-shaded point clouds, viewed from +Z (the body's front), Y up."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib.collections import PolyCollection

LIGHT = np.array([0.3, 0.5, 1.0]) / np.linalg.norm([0.3, 0.5, 1.0])
SKIN = (0.62, 0.7, 0.85)
CLOTH = (0.85, 0.55, 0.35)

# (centre x, centre y, half extent) of a square view; None frames each panel on its content
Bounds = tuple[float, float, float]


def _rotate(vertices: np.ndarray, yaw_deg: float) -> np.ndarray:
    a = np.deg2rad(yaw_deg)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return vertices @ rot.T


def draw_mesh(
    ax,
    vertices: np.ndarray,
    faces: np.ndarray,
    color=SKIN,
    yaw_deg: float = 0.0,
    face_colors: np.ndarray | None = None,
    bounds: Bounds | None = None,
) -> None:
    """vertices (V, 3), faces (F, 3) -> flat-shaded triangles on `ax`; face_colors (F, 3)
    overrides the single `color` per face (e.g. cloth against skin)."""
    v = _rotate(np.asarray(vertices, np.float64), yaw_deg)
    tri = v[np.asarray(faces)]  # (F, 3, 3)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    front = normals[:, 2] > 0  # camera looks down -Z: keep faces facing it
    base = np.broadcast_to(np.asarray(color, np.float64), (len(tri), 3)) if face_colors is None else face_colors
    tri, normals, base = tri[front], normals[front], np.asarray(base)[front]
    order = np.argsort(tri[:, :, 2].mean(1))  # far to near
    shade = 0.25 + 0.75 * np.clip(normals[order] @ LIGHT, 0, 1)
    colors = np.clip(base[order] * shade[:, None], 0, 1)
    ax.add_collection(PolyCollection(tri[order][:, :, :2], facecolors=colors, edgecolors="none", antialiased=False))
    _frame(ax, v, bounds)


def draw_points(ax, points: np.ndarray, size: float = 0.3, yaw_deg: float = 0.0, bounds: Bounds | None = None) -> None:
    """points (N, 3) coloured by depth (near = bright)."""
    p = _rotate(np.asarray(points, np.float64), yaw_deg)
    order = np.argsort(p[:, 2])
    ax.scatter(p[order, 0], p[order, 1], c=p[order, 2], cmap="viridis", s=size, linewidths=0)
    _frame(ax, p, bounds)


def content_bounds(arrays: list[np.ndarray], yaw_deg: float = 0.0) -> Bounds:
    """One square view holding every (N, 3) array: a filmstrip then shows true motion and
    size instead of re-zooming each panel."""
    pts = np.concatenate([_rotate(np.asarray(a, np.float64).reshape(-1, 3), yaw_deg) for a in arrays])
    lo, hi = pts.min(0), pts.max(0)
    return float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2, max(hi[0] - lo[0], hi[1] - lo[1]) / 2 * 1.05 + 1e-6


def _frame(ax, v: np.ndarray, bounds: Bounds | None) -> None:
    cx, cy, half = bounds if bounds is not None else content_bounds([v])
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy - half, cy + half)
    ax.set_aspect("equal")
    ax.axis("off")
