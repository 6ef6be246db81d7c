"""A coarse-to-fine mesh hierarchy for the CAPE-style offset decoder.

Levels come from repeated quadric decimation (each level keeps about half the triangles,
so about half the vertices, of the one above). Each level carries the scaled Laplacian
L~ = 2 L / lambda_max - I of its graph (L = I - D^-1/2 A D^-1/2) for Chebyshev
convolutions, and each pair of consecutive levels a sparse up-sampling matrix that writes
every fine vertex as the barycentric combination of its closest coarse triangle.

Hierarchies are cached as `.npz` files named by a hash of the mesh and the build settings.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import torch
from scipy.sparse.linalg import ArpackNoConvergence, eigsh
from scipy.spatial import cKDTree
from tqdm import tqdm

from h4d.errors import InputError
from h4d.io import load_npz, save_npz_atomic

HIERARCHY_FORMAT = 1
CANDIDATE_TRIANGLES = 8  # nearest triangle centroids that give the first distance bound


@dataclass
class MeshHierarchy:
    """Level 0 is the input mesh; level i+1 has about half the vertices of level i."""

    vertices: list[np.ndarray]  # per level (V_i, 3) float64
    faces: list[np.ndarray]  # per level (F_i, 3) int64
    laplacians: list[sp.csr_matrix]  # per level (V_i, V_i) scaled Laplacian
    upsamplers: list[sp.csr_matrix]  # [i] maps level i+1 -> level i: (V_i, V_{i+1}), rows sum to 1
    mesh_hash: str

    @property
    def num_levels(self) -> int:
        return len(self.vertices)

    @property
    def level_sizes(self) -> list[int]:
        return [int(v.shape[0]) for v in self.vertices]

    def torch_laplacians(self, dtype: torch.dtype = torch.float32) -> list[torch.Tensor]:
        return [_to_torch_sparse(m, dtype) for m in self.laplacians]

    def torch_upsamplers(self, dtype: torch.dtype = torch.float32) -> list[torch.Tensor]:
        return [_to_torch_sparse(m, dtype) for m in self.upsamplers]

    # ------------------------------------------------------------------ cache files
    def save(self, path: str | Path) -> None:
        arrays: dict[str, np.ndarray] = {
            "format": np.array(HIERARCHY_FORMAT),
            "mesh_hash": np.array(self.mesh_hash),
            "num_levels": np.array(self.num_levels),
        }
        for i in range(self.num_levels):
            arrays[f"vertices_{i}"] = self.vertices[i]
            arrays[f"faces_{i}"] = self.faces[i]
            _put_sparse(arrays, f"laplacian_{i}", self.laplacians[i])
        for i, up in enumerate(self.upsamplers):
            _put_sparse(arrays, f"upsample_{i}", up)
        save_npz_atomic(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "MeshHierarchy":
        path = Path(path)
        arrays = load_npz(path, "mesh hierarchy")
        try:
            if int(arrays["format"]) != HIERARCHY_FORMAT:
                raise InputError(f"unsupported mesh hierarchy format {int(arrays['format'])}", path)
            n = int(arrays["num_levels"])
            vertices = [arrays[f"vertices_{i}"].astype(np.float64) for i in range(n)]
            faces = [arrays[f"faces_{i}"].astype(np.int64) for i in range(n)]
            sizes = [v.shape[0] for v in vertices]
            laplacians = [_get_sparse(arrays, f"laplacian_{i}", (sizes[i], sizes[i]), path) for i in range(n)]
            upsamplers = [_get_sparse(arrays, f"upsample_{i}", (sizes[i], sizes[i + 1]), path) for i in range(n - 1)]
            mesh_hash = str(arrays["mesh_hash"])
        except KeyError as exc:
            raise InputError(f"mesh hierarchy is missing key {exc}", path) from None
        return cls(vertices, faces, laplacians, upsamplers, mesh_hash)


def build_mesh_hierarchy(
    vertices: np.ndarray, faces: np.ndarray, num_levels: int = 4, cache_dir: str | Path | None = None
) -> MeshHierarchy:
    """Build (or load from `cache_dir`) a hierarchy of `num_levels` levels for a triangle mesh."""
    vertices, faces = _check_mesh(vertices, faces)
    if num_levels < 1:
        raise InputError(f"num_levels must be >= 1, got {num_levels}")
    key = mesh_hash(vertices, faces, num_levels)
    cache_file = None if cache_dir is None else Path(cache_dir) / f"mesh_hierarchy_{key}.npz"
    if cache_file is not None and cache_file.exists():
        cached = MeshHierarchy.load(cache_file)
        if cached.mesh_hash == key:
            return cached
    level_vertices, level_faces = [vertices], [faces]
    for _ in tqdm(range(num_levels - 1), desc="mesh hierarchy", unit="level", leave=False):
        coarse_v, coarse_f = decimate_half(level_vertices[-1], level_faces[-1])
        level_vertices.append(coarse_v)
        level_faces.append(coarse_f)
    laplacians = [scaled_laplacian(v.shape[0], f) for v, f in zip(level_vertices, level_faces)]
    upsamplers = [
        barycentric_upsampling(level_vertices[i], level_vertices[i + 1], level_faces[i + 1])
        for i in range(num_levels - 1)
    ]
    hierarchy = MeshHierarchy(level_vertices, level_faces, laplacians, upsamplers, key)
    if cache_file is not None:
        hierarchy.save(cache_file)
    return hierarchy


def mesh_hash(vertices: np.ndarray, faces: np.ndarray, num_levels: int) -> str:
    h = hashlib.sha256()
    h.update(f"format={HIERARCHY_FORMAT};levels={num_levels};".encode())
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()[:16]


def decimate_half(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation to half the triangles (about half the vertices on a closed mesh)."""
    import fast_simplification  # build-time dependency: cached hierarchies do not need it

    coarse_v, coarse_f = fast_simplification.simplify(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int32),
        target_reduction=0.5,
    )
    coarse_v, coarse_f = _drop_unreferenced(np.asarray(coarse_v, np.float64), np.asarray(coarse_f, np.int64))
    if coarse_f.shape[0] == 0:
        raise InputError(f"decimating a mesh of {faces.shape[0]} faces left no faces: use fewer levels")
    return coarse_v, coarse_f


def scaled_laplacian(num_vertices: int, faces: np.ndarray) -> sp.csr_matrix:
    """L~ = 2 L / lambda_max - I, L = I - D^-1/2 A D^-1/2 of the edge graph (spectrum in [-1, 1])."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=0)
    edges = np.concatenate([edges, edges[:, ::-1]], axis=0)
    adjacency = sp.coo_matrix(
        (np.ones(edges.shape[0]), (edges[:, 0], edges[:, 1])), shape=(num_vertices, num_vertices)
    ).tocsr()
    adjacency.data[:] = 1.0  # duplicates from shared edges were summed
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    inv_sqrt = np.where(degree > 0, 1.0 / np.sqrt(np.maximum(degree, 1e-12)), 0.0)
    d = sp.diags(inv_sqrt)
    identity = sp.identity(num_vertices, format="csr")
    laplacian = (identity - d @ adjacency @ d).tocsr()
    lambda_max = _largest_eigenvalue(laplacian)
    return ((2.0 / lambda_max) * laplacian - identity).tocsr()


def barycentric_upsampling(
    fine_vertices: np.ndarray, coarse_vertices: np.ndarray, coarse_faces: np.ndarray
) -> sp.csr_matrix:
    """(V_fine, V_coarse) matrix U with U @ coarse = closest points of the fine vertices on
    the coarse surface; row i holds the barycentric weights of that point (they sum to 1)."""
    triangles = coarse_vertices[coarse_faces]  # (F, 3, 3)
    num_fine = fine_vertices.shape[0]
    centroids = triangles.mean(axis=1)
    radii = np.sqrt(((triangles - centroids[:, None]) ** 2).sum(-1)).max(axis=1)  # (F,)
    tree = cKDTree(centroids)
    # 1) an upper bound on each vertex's distance from a few nearby triangles
    k = min(CANDIDATE_TRIANGLES, coarse_faces.shape[0])
    _, near = tree.query(fine_vertices, k=k)
    near = near.reshape(num_fine, k)
    _, bary = closest_point_on_triangles(fine_vertices[:, None, :], triangles[near])
    bound = np.sqrt(_dist2(fine_vertices[:, None, :], _combine(bary, *_corners(triangles[near]))).min(axis=1))
    # 2) every triangle that could be closer: |p - centroid| - radius <= bound(p). Balls are
    # drawn around triangles (each with its own radius) so one large sliver triangle does
    # not inflate the search for every vertex.
    balls = cKDTree(fine_vertices).query_ball_point(centroids, radii + bound.max() + 1e-12)
    counts = np.array([len(b) for b in balls])
    candidate = np.repeat(np.arange(coarse_faces.shape[0]), counts)
    owner = np.concatenate([np.asarray(b, dtype=np.int64) for b in balls])
    gap = np.sqrt(_dist2(fine_vertices[owner], centroids[candidate])) - radii[candidate]
    keep = gap <= bound[owner] + 1e-12
    owner, candidate = owner[keep], candidate[keep]
    closest, bary = closest_point_on_triangles(fine_vertices[owner], triangles[candidate])
    dist2 = _dist2(closest, fine_vertices[owner])
    # per vertex, the candidate with the smallest distance (lexsort: vertex, then distance)
    order = np.lexsort((dist2, owner))
    first = order[np.searchsorted(owner[order], np.arange(num_fine))]
    weights = bary[first]  # (Vf, 3)
    corner_ids = coarse_faces[candidate[first]]  # (Vf, 3)
    rows = np.arange(num_fine)
    matrix = sp.coo_matrix(
        (weights.ravel(), (np.repeat(rows, 3), corner_ids.ravel())), shape=(num_fine, coarse_vertices.shape[0])
    ).tocsr()  # repeated corners of degenerate triangles are summed
    matrix.eliminate_zeros()
    return matrix


def _corners(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return triangles[..., 0, :], triangles[..., 1, :], triangles[..., 2, :]


def closest_point_on_triangles(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """points (..., 3), triangles (..., 3, 3) broadcast together -> closest points (..., 3) and
    their barycentric weights (..., 3), each in [0, 1] and summing to 1."""
    a, b, c = triangles[..., 0, :], triangles[..., 1, :], triangles[..., 2, :]
    points = np.broadcast_to(points, a.shape)
    # Candidate 1: the projection onto the plane, valid when it falls inside the triangle.
    ab, ac, ap = b - a, c - a, points - a
    d00, d01, d11 = (ab * ab).sum(-1), (ab * ac).sum(-1), (ac * ac).sum(-1)
    d20, d21 = (ap * ab).sum(-1), (ap * ac).sum(-1)
    denom = d00 * d11 - d01 * d01
    ok = denom > 1e-30 * np.maximum(d00 * d11, 1e-300)
    safe = np.where(ok, denom, 1.0)
    v = (d11 * d20 - d01 * d21) / safe
    w = (d00 * d21 - d01 * d20) / safe
    u = 1.0 - v - w
    inside = ok & (u >= 0) & (v >= 0) & (w >= 0)
    best_bary = np.stack([u, v, w], axis=-1)
    best_dist = np.where(inside, _dist2(points, _combine(best_bary, a, b, c)), np.inf)
    best_bary = np.where(inside[..., None], best_bary, 0.0)
    # Candidates 2-4: the closest point on each edge (this also covers degenerate triangles).
    for i, j in ((0, 1), (1, 2), (2, 0)):
        p_i, p_j = triangles[..., i, :], triangles[..., j, :]
        edge = p_j - p_i
        length2 = (edge * edge).sum(-1)
        t = np.clip(((points - p_i) * edge).sum(-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        t = np.where(length2 > 0, t, 0.0)
        bary = np.zeros(best_bary.shape)
        bary[..., i] = 1.0 - t
        bary[..., j] = t
        dist = _dist2(points, _combine(bary, a, b, c))
        better = dist < best_dist
        best_dist = np.where(better, dist, best_dist)
        best_bary = np.where(better[..., None], bary, best_bary)
    return _combine(best_bary, a, b, c), best_bary


def _combine(bary: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return bary[..., 0:1] * a + bary[..., 1:2] * b + bary[..., 2:3] * c


def _dist2(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return ((x - y) ** 2).sum(-1)


def _largest_eigenvalue(laplacian: sp.csr_matrix) -> float:
    if laplacian.shape[0] < 3:
        return float(np.linalg.eigvalsh(laplacian.toarray()).max()) or 2.0
    try:
        value = float(eigsh(laplacian, k=1, which="LA", return_eigenvectors=False, tol=1e-6)[0])
    except ArpackNoConvergence:
        value = 2.0  # the normalised Laplacian's spectrum is bounded by 2
    return value if value > 1e-8 else 2.0


def _drop_unreferenced(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used = np.unique(faces)
    remap = np.full(vertices.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.shape[0])
    return vertices[used], remap[faces]


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] == 0:
        raise InputError(f"mesh vertices must be (V, 3) with V > 0, got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] == 0:
        raise InputError(f"mesh faces must be (F, 3) with F > 0, got {faces.shape}")
    if not np.isfinite(vertices).all():
        raise InputError("mesh vertices contain NaN or infinite values")
    if faces.dtype.kind not in "iu" or faces.min() < 0 or faces.max() >= vertices.shape[0]:
        raise InputError(f"mesh faces must be integer indices in [0, {vertices.shape[0]})")
    return vertices, faces.astype(np.int64)


def _to_torch_sparse(matrix: sp.spmatrix, dtype: torch.dtype) -> torch.Tensor:
    coo = matrix.tocoo()
    indices = torch.as_tensor(np.stack([coo.row, coo.col]).astype(np.int64))
    values = torch.as_tensor(coo.data, dtype=dtype)
    return torch.sparse_coo_tensor(indices, values, coo.shape, check_invariants=True).coalesce()


def _put_sparse(arrays: dict[str, np.ndarray], name: str, matrix: sp.spmatrix) -> None:
    coo = matrix.tocoo()
    arrays[f"{name}_rows"] = coo.row.astype(np.int64)
    arrays[f"{name}_cols"] = coo.col.astype(np.int64)
    arrays[f"{name}_values"] = coo.data.astype(np.float64)


def _get_sparse(arrays: dict[str, np.ndarray], name: str, shape: tuple[int, int], path: Path) -> sp.csr_matrix:
    rows, cols, values = arrays[f"{name}_rows"], arrays[f"{name}_cols"], arrays[f"{name}_values"]
    if not (rows.shape == cols.shape == values.shape) or rows.ndim != 1:
        raise InputError(f"{name}: index and value arrays differ in length", path)
    if rows.size and (rows.min() < 0 or rows.max() >= shape[0] or cols.min() < 0 or cols.max() >= shape[1]):
        raise InputError(f"{name}: indices outside the {shape} matrix", path)
    if not np.isfinite(values).all():
        raise InputError(f"{name}: values contain NaN or infinite numbers", path)
    return sp.coo_matrix((values, (rows, cols)), shape=shape).tocsr()
