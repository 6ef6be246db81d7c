"""Small triangle-mesh helpers the clothing code needs (numpy / scipy only)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals (F, 3); the cross product's length is twice the face area."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(v1 - v0, v2 - v0)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3)."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    n_area = np.cross(v1 - v0, v2 - v0)  # (F, 3), length = 2 * area
    corners, count = faces.reshape(-1), len(vertices)
    per_corner = np.repeat(n_area, 3, axis=0)  # each face's vector at its 3 corners (np.add.at is ~20x slower)
    out = np.stack([np.bincount(corners, per_corner[:, k], count) for k in range(3)], axis=1)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) a third of the area of every face around each vertex (they sum to the mesh's area)."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
    return np.bincount(faces.reshape(-1), np.repeat(area / 3.0, 3), len(vertices))


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """`count` area-weighted points (count, 3) on the mesh and the face each lies on (count,)."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
    face_ids = rng.choice(len(faces), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)  # uniform on the triangle
    a, b = 1.0 - s, s * (1.0 - r2)
    c = 1.0 - a - b
    points = a[:, None] * v0[face_ids] + b[:, None] * v1[face_ids] + c[:, None] * v2[face_ids]
    return points, face_ids


def vertex_adjacency(faces: np.ndarray, num_vertices: int) -> sp.csr_matrix:
    """Symmetric 0/1 vertex adjacency (V, V) from triangle edges."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.concatenate([edges, edges[:, ::-1]])
    adj = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(num_vertices, num_vertices))
    adj = adj.tocsr()
    adj.data[:] = 1.0
    return adj


def signed_distance(
    points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, samples: int = 400_000, seed: int = 0
) -> np.ndarray:
    """Approximate signed distance (N,) of points to a closed-ish surface: distance to the
    nearest of dense surface samples, positive on the side the face normal points to.
    Accurate to about the sample spacing (≈2 mm for a body at 400k samples)."""
    rng = np.random.default_rng(seed)
    surf, fid = sample_surface(vertices, faces, samples, rng)
    normals = face_normals(vertices, faces)[fid]
    dist, nearest = cKDTree(surf).query(points)
    sign = np.sign(np.einsum("nc,nc->n", points - surf[nearest], normals[nearest]))
    return dist * np.where(sign == 0, 1.0, sign)
