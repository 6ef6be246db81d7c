"""Write meshes and point clouds as .ply / .obj (trimesh), atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from h4d.errors import InputError
from h4d.io import write_bytes_atomic
from h4d.viz.mesh_check import check_mesh_arrays


def export_mesh(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    path = Path(path)
    if path.suffix.lower() not in (".ply", ".obj"):
        raise InputError("mesh export supports .ply and .obj", path)
    vertices, faces = np.asarray(vertices, np.float64), np.asarray(faces)
    if vertices.ndim != 2:
        raise InputError(f"one mesh is (V, 3) vertices, got {vertices.shape}", path)
    check_mesh_arrays(vertices, faces, path)
    faces = faces.astype(np.int64)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    write_bytes_atomic(path, _as_bytes(mesh.export(file_type=path.suffix[1:].lower())))
    return path


def check_result_arrays(result: dict, where) -> None:
    """A result.npz's arrays are one consistent, finite sequence, checked before any file of an
    export is written: (T, V, 3) clothed and naked vertices, (F, 3) faces indexing them, (T, 72)
    poses, (T, B) betas and (T, 3) translation."""
    clothed, naked = np.asarray(result["vertices_clothed"]), np.asarray(result["vertices_naked"])
    if clothed.ndim != 3 or clothed.shape[-1] != 3 or clothed.shape != naked.shape:
        raise InputError(
            f"vertices_clothed and vertices_naked must both be (T, V, 3), got {clothed.shape} and {naked.shape}", where
        )
    frames = len(clothed)
    if frames == 0:
        raise InputError("the result has no frames", where)
    expect = {"poses": (frames, None), "betas": (frames, None), "translation": (frames, 3)}
    for key, (rows, cols) in expect.items():
        value = np.asarray(result[key])
        if value.ndim != 2 or value.shape[0] != rows or (cols is not None and value.shape[1] != cols):
            raise InputError(f"{key} must be ({frames}, {cols or '*'}) for {frames} frames, got {value.shape}", where)
    for key in ("vertices_clothed", "vertices_naked", "poses", "betas", "translation"):
        value = np.asarray(result[key])
        if not np.issubdtype(value.dtype, np.floating) or not np.isfinite(value).all():
            bad = (
                int((~np.isfinite(value)).any(axis=tuple(range(1, value.ndim))).sum()) if value.dtype.kind == "f" else 0
            )
            raise InputError(f"{key} holds NaN or infinite values ({bad} of {frames} frames): nothing written", where)
    check_mesh_arrays(clothed[0], result["faces"], where)


def export_points(path: str | Path, points: np.ndarray) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise InputError("point clouds export as .ply", path)
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"need points (N, 3), got {points.shape}", path)
    if not np.isfinite(points).all():
        raise InputError("the points hold NaN or infinite values: nothing written", path)
    write_bytes_atomic(path, _as_bytes(trimesh.PointCloud(points).export(file_type="ply")))
    return path


def _as_bytes(data) -> bytes:
    return data.encode() if isinstance(data, str) else data
