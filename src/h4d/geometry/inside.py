"""Inside tests against closed triangle meshes, by the generalised winding number
(libigl's fast winding number; Jacobson et al. 2013 / Barill et al. 2018).

Posed bodies self-intersect (an arm through the torso, thighs pressed together): ray parity
flips inside such overlaps, while the winding number there is 2, still "inside" for the
threshold 0.5. About 0.15 s for 100k queries on a 14k-face mesh on one core.
"""

from __future__ import annotations

import numpy as np

from h4d.errors import InputError


def winding_numbers(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """vertices (V, 3), faces (F, 3), queries (Q, 3) -> (Q,) generalised winding numbers
    (1 inside a closed, outward-oriented mesh, 0 outside, 2 where two parts overlap)."""
    import igl

    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    queries = np.ascontiguousarray(queries, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"mesh must be vertices (V, 3) and faces (F, 3), got {vertices.shape} and {faces.shape}")
    if queries.ndim != 2 or queries.shape[1] != 3:
        raise InputError(f"query points must be (Q, 3), got {queries.shape}")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InputError(f"faces index vertices outside 0..{len(vertices) - 1}")
    if not np.isfinite(vertices).all():
        raise InputError("mesh vertices contain NaN or infinite values")
    if len(queries) == 0:
        return np.zeros(0)
    return np.asarray(igl.fast_winding_number(vertices, faces, queries))


def inside_mesh(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """(Q,) bool: winding number above 0.5."""
    return winding_numbers(vertices, faces, queries) > 0.5
