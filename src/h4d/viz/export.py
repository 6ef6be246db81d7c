"""Write meshes and point clouds as .ply / .obj (trimesh), atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from h4d.errors import InputError
from h4d.io import write_bytes_atomic


def export_mesh(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    path = Path(path)
    if path.suffix.lower() not in (".ply", ".obj"):
        raise InputError("mesh export supports .ply and .obj", path)
    vertices, faces = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"need vertices (V, 3) and faces (F, 3), got {vertices.shape}, {faces.shape}", path)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    write_bytes_atomic(path, _as_bytes(mesh.export(file_type=path.suffix[1:].lower())))
    return path


def export_points(path: str | Path, points: np.ndarray) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise InputError("point clouds export as .ply", path)
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"need points (N, 3), got {points.shape}", path)
    write_bytes_atomic(path, _as_bytes(trimesh.PointCloud(points).export(file_type="ply")))
    return path


def _as_bytes(data) -> bytes:
    return data.encode() if isinstance(data, str) else data
