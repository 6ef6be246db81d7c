"""The one check of a mesh sequence before anything is written from it (OBJ / PLY export, glb
sequences, the viewer): shapes, finite vertices, faces that are integer indices of them."""

from __future__ import annotations

import numpy as np

from h4d.errors import InputError


def check_mesh_arrays(vertices: np.ndarray, faces: np.ndarray, where=None, what: str = "") -> None:
    """vertices (V, 3) or (T, V, 3), faces (F, 3) -> InputError naming `where` (a file) and
    `what` (a prefix such as "mesh layer 'clothed': ") for the first problem found."""
    vertices, faces = np.asarray(vertices), np.asarray(faces)
    if vertices.ndim not in (2, 3) or vertices.shape[-1] != 3 or vertices.shape[-2] == 0:
        raise InputError(f"{what}vertices must be (V, 3) or (T, V, 3), got {vertices.shape}", where)
    count = vertices.shape[-2]
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"{what}faces must be (F, 3), got {faces.shape}", where)
    if not np.issubdtype(faces.dtype, np.integer):
        raise InputError(f"{what}faces must be integer vertex indices, got {faces.dtype}", where)
    if len(faces) and (faces.min() < 0 or faces.max() >= count):
        bad = int(faces.min()) if faces.min() < 0 else int(faces.max())
        raise InputError(
            f"{what}faces must index the {count} vertices: index {bad} is outside 0..{count - 1}; nothing written",
            where,
        )
    if not np.issubdtype(vertices.dtype, np.number) or not np.isfinite(vertices).all():
        raise InputError(f"{what}the vertices hold NaN or infinite values: nothing written", where)
