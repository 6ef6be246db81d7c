"""A dressed body -> per-vertex canonical clothing offsets (CAPE's `v_cano - minimal body`).

Definitions (canonical T-pose, metres):
- A body vertex p with outward unit normal n is *covered* when the ray p + t n,
  t in [-reach_in, reach_out], passes within `hit_radius` of a garment surface whose
  normal is roughly parallel to the ray (|cos| >= `min_cos`, which rejects grazing hits
  such as the chin ray meeting a collar rim), and only a garment point that "belongs" to p
  counts: p must be nearly as close to it as the nearest body point is
  (|q - p| <= (1 + nearest_slack) * dist(q, body) + nearest_margin), so a shoulder ray
  does not pick up the collar and an eyelid does not pick up the fringe above it.
  Garment surfaces are the union of all garments worn (suit, hair, shoes, hat).
- Its offset is d * n, with d the ray distance to the outermost surface of the first layer
  it meets (surfaces within `layer_gap` of the first hit count as one layer: stacked hair
  cards, a jacket over a shirt; a farther surface, e.g. the other trouser leg, does not).
  d is at least `min_thickness` (garment parts modelled inside the skin still add cloth).
- Uncovered vertices get exactly 0. The field d is cleaned on the body mesh: a vertex
  whose 1-ring is >= 60 % covered is covered too (closes pinholes the sampled garment
  surface leaves), a 1-ring median removes isolated spikes, and a few Laplacian steps with
  uncovered vertices held at 0 smooth it (offsets taper over about one ring at borders).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from h4d.clothing.surface import face_normals, sample_surface, vertex_adjacency, vertex_normals
from h4d.errors import InputError


@dataclass(frozen=True)
class GarmentMesh:
    """A fitted garment surface in the body's canonical frame."""

    name: str
    kind: str  # "suit" | "hair" | "shoes" | "hat"
    vertices: np.ndarray  # (P, 3)
    faces: np.ndarray  # (F, 3) int


@dataclass(frozen=True)
class OffsetField:
    offsets: np.ndarray  # (V, 3) float32 canonical displacement of each body vertex
    covered: np.ndarray  # (V,) bool
    garment: np.ndarray  # (V,) int16 index of the garment giving the offset, -1 if uncovered


def garment_offsets(
    body_vertices: np.ndarray,
    body_faces: np.ndarray,
    garments: Sequence[GarmentMesh],
    *,
    reach_out: float = 0.15,
    reach_in: float = 0.015,
    step: float = 0.003,
    sample_spacing: float = 0.003,
    hit_radius: float = 0.0045,
    min_cos: float = 0.3,
    nearest_slack: float = 0.5,
    nearest_margin: float = 0.01,
    layer_gap: float = 0.02,
    min_thickness: float = 0.002,
    smooth_iters: int = 3,
    seed: int = 0,
) -> OffsetField:
    body_vertices = np.asarray(body_vertices, np.float64)
    body_faces = np.asarray(body_faces, np.int64)
    if body_vertices.ndim != 2 or body_vertices.shape[1] != 3 or len(body_vertices) == 0:
        raise InputError(f"body vertices must be (V, 3), got {body_vertices.shape}")
    if not np.isfinite(body_vertices).all():
        raise InputError("body vertices contain NaN or infinite values")
    num_vertices = len(body_vertices)
    _check_faces(body_faces, num_vertices, "body")
    normals = vertex_normals(body_vertices, body_faces)
    if not garments:
        zero = np.zeros((num_vertices, 3), np.float32)
        return OffsetField(zero, np.zeros(num_vertices, bool), np.full(num_vertices, -1, np.int16))

    rng = np.random.default_rng(seed)
    pts, nrm, owner = [], [], []
    for gi, g in enumerate(garments):
        gv = np.asarray(g.vertices, np.float64)
        gf = np.asarray(g.faces, np.int64)
        if gv.ndim != 2 or gv.shape[1] != 3 or not np.isfinite(gv).all():
            raise InputError(f"garment {g.name!r} needs finite (P, 3) vertices, got shape {gv.shape}")
        _check_faces(gf, len(gv), f"garment {g.name!r}")
        area = 0.5 * np.linalg.norm(np.cross(gv[gf[:, 1]] - gv[gf[:, 0]], gv[gf[:, 2]] - gv[gf[:, 0]]), axis=1).sum()
        count = int(min(max(area / sample_spacing**2, 1000), 600_000))
        p, fid = sample_surface(gv, gf, count, rng)
        pts.append(p)
        nrm.append(face_normals(gv, gf)[fid])
        owner.append(np.full(count, gi, np.int16))
    samples = np.concatenate(pts)
    sample_normals = np.concatenate(nrm)
    sample_owner = np.concatenate(owner)
    tree = cKDTree(samples)

    # March every vertex's normal ray and look up the nearest garment sample at each step.
    ts = np.arange(-reach_in, reach_out + 1e-9, step)  # (S,)
    ray_points = body_vertices[:, None, :] + ts[None, :, None] * normals[:, None, :]  # (V, S, 3)
    dist, idx = tree.query(ray_points.reshape(-1, 3), distance_upper_bound=hit_radius)
    dist = dist.reshape(num_vertices, len(ts))
    idx = idx.reshape(num_vertices, len(ts))
    hit = np.isfinite(dist)
    safe_idx = np.where(hit, idx, 0)
    cos = np.abs(np.einsum("vsc,vc->vs", sample_normals[safe_idx], normals))
    hit &= cos >= min_cos
    # A hit only counts when the ray's vertex is about as near to the garment sample as the
    # body is (the sample "belongs" to that vertex); distances only for the samples hit.
    hit_samples = np.unique(safe_idx[hit])
    body_samples, _ = sample_surface(body_vertices, body_faces, 150_000, rng)
    sample_body_dist = np.full(len(samples), np.inf)
    sample_body_dist[hit_samples] = cKDTree(body_samples).query(samples[hit_samples])[0]
    ray_len = np.linalg.norm(samples[safe_idx] - body_vertices[:, None, :], axis=-1)
    hit &= ray_len <= sample_body_dist[safe_idx] * (1.0 + nearest_slack) + nearest_margin
    # exact ray distance of the hit sample (finer than the step)
    t_hit = np.einsum("vsc,vc->vs", samples[safe_idx] - body_vertices[:, None, :], normals)

    covered = hit.any(axis=1)
    first = np.argmax(hit, axis=1)  # first hit step (0 when none; masked by `covered`)
    t_first = ts[first]
    in_layer = hit & (ts[None, :] <= (t_first + layer_gap)[:, None])
    t_layer = np.where(in_layer, t_hit, -np.inf)
    last = np.argmax(t_layer, axis=1)
    depth = np.where(covered, np.maximum(t_layer[np.arange(num_vertices), last], min_thickness), 0.0)
    garment = np.where(covered, sample_owner[safe_idx[np.arange(num_vertices), last]], -1).astype(np.int16)

    depth, covered = _clean_field(depth, covered, body_faces, num_vertices, smooth_iters)
    offsets = (depth[:, None] * normals).astype(np.float32)
    # pinholes closed by the cleanup take their most common neighbouring garment
    filled = np.nonzero(covered & (garment < 0))[0]
    if filled.size:
        adj = vertex_adjacency(body_faces, num_vertices)
        for v in filled:
            ring = garment[adj.indices[adj.indptr[v] : adj.indptr[v + 1]]]
            ring = ring[ring >= 0]
            garment[v] = np.bincount(ring).argmax() if ring.size else 0
    return OffsetField(offsets=offsets, covered=covered, garment=garment)


def _check_faces(faces: np.ndarray, num_vertices: int, what: str) -> None:
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise InputError(f"{what} faces must be (F, 3) triangles, got {faces.shape}")
    if faces.min() < 0 or faces.max() >= num_vertices:
        raise InputError(f"{what} faces refer to vertices outside 0..{num_vertices - 1}")


def _ring_table(adj, values: np.ndarray) -> np.ndarray:
    """(V, max_degree) neighbour values, NaN-padded."""
    indptr, nbrs = adj.indptr, adj.indices
    deg = np.diff(indptr)
    table = np.full((adj.shape[0], int(deg.max(initial=1))), np.nan)
    rows = np.repeat(np.arange(adj.shape[0]), deg)
    cols = np.arange(len(nbrs)) - np.repeat(indptr[:-1], deg)
    table[rows, cols] = values[nbrs]
    return table


def _clean_field(
    depth: np.ndarray, covered: np.ndarray, faces: np.ndarray, num_vertices: int, iters: int
) -> tuple[np.ndarray, np.ndarray]:
    """Close pinholes, 1-ring median (spike removal), then Laplacian smoothing; uncovered
    vertices stay 0. Returns the cleaned depth (0 where uncovered) and the closed coverage."""
    adj = vertex_adjacency(faces, num_vertices)
    degree = np.maximum(np.asarray(adj.sum(axis=1)).ravel(), 1.0)
    # close pinholes: a missed vertex whose ring is mostly covered is covered too
    covered = covered | ((adj @ covered.astype(np.float64)) / degree >= 0.6)
    # 1-ring median over covered neighbours (and the vertex itself when it was hit)
    ring_vals = _ring_table(adj, np.where(depth > 0, depth, np.nan))
    self_val = np.where(depth > 0, depth, np.nan)
    stacked = np.concatenate([ring_vals, self_val[:, None]], axis=1)
    has = np.isfinite(stacked).sum(axis=1) >= 2
    with np.errstate(all="ignore"):
        med = np.nanmedian(np.where(has[:, None], stacked, 0.0), axis=1)
    out = np.where(covered & has, med, np.where(covered, depth, 0.0))
    for _ in range(iters):
        mean_nbr = (adj @ out) / degree
        out = np.where(covered, 0.5 * out + 0.5 * mean_nbr, 0.0)
    return out, covered
