"""Nearest neighbours on the CPU: KD-trees (pykdtree, float32), never an N x M distance matrix.

    dist, idx = nearest(query (N, 3), reference (M, 3))       # one cloud
    trees = KDTrees(observed_frames)                            # build once, query every iteration
    dist, idx = trees.query(t, predicted_points[t])

Building a tree over 8192 points and answering 8192 queries takes ~7 ms on one core of this
machine (as fast as scipy's cKDTree; 1.4-1.7x faster at 100k x 100k, ~0.1 s), against ~0.55 s
and 256 MB for the dense 8192 x 8192 distance matrix it replaces (BENCHMARKS.md "Nearest
neighbours"). float32 coordinates: 0.1 um steps at 2 m.
"""

from __future__ import annotations

import numpy as np
from pykdtree.kdtree import KDTree

from h4d.errors import InputError


def _as_points(points, name: str) -> np.ndarray:
    array = np.ascontiguousarray(
        points.detach().cpu().numpy() if hasattr(points, "detach") else points, dtype=np.float32
    )
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{name} must be (N, 3), got {array.shape}")
    if len(array) == 0:
        raise InputError(f"{name} is empty")
    if not np.isfinite(array).all():
        raise InputError(f"{name} contains NaN or infinite values")
    return array


def nearest(query, reference) -> tuple[np.ndarray, np.ndarray]:
    """For each query point, the distance to and index of its nearest reference point:
    (N, 3), (M, 3) arrays or tensors -> (N,) float64 distances, (N,) int64 indices (the points are
    taken to float32; scipy's KD-tree computes the distances in float64)."""
    tree = KDTree(_as_points(reference, "reference points"), leafsize=16)
    return _query(tree, _as_points(query, "query points"))


def _query(tree: KDTree, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dist, idx = tree.query(query, k=1)
    return dist, idx.astype(np.int64)


class KDTrees:
    """One KD-tree per frame of a fixed point sequence (observations do not move while a fit
    runs, so their trees are built once)."""

    def __init__(self, frames):
        self.points = [_as_points(f, f"frame {i} points") for i, f in enumerate(frames)]
        self.trees = [KDTree(p, leafsize=16) for p in self.points]

    def __len__(self) -> int:
        return len(self.trees)

    def query(self, frame: int, query) -> tuple[np.ndarray, np.ndarray]:
        return _query(self.trees[frame], _as_points(query, "query points"))


def neighbour_indices(points, k: int):
    """The k nearest other points of every point of every cloud: (M, N, 3) tensor -> (M, N, k)
    long tensor on the same device (k is capped at N - 1). A KD-tree per cloud on the CPU; on a
    GPU the (M, N, N) distances and a top-k, which stay there (a round trip to the CPU per
    forward pass would cost more than the search). For local features of point networks; not
    differentiated."""
    import torch

    if points.ndim != 3 or points.shape[-1] != 3:
        raise InputError(f"points must be (M, N, 3), got {tuple(points.shape)}")
    m, n, _ = points.shape
    k = min(int(k), n - 1)
    if k < 1:
        return torch.zeros(m, n, 0, dtype=torch.long, device=points.device)
    if points.device.type != "cpu":
        return dense_neighbour_indices(points, k)
    clouds = np.ascontiguousarray(points.detach().cpu().numpy(), dtype=np.float32)
    out = np.empty((m, n, k), dtype=np.int64)
    for i, cloud in enumerate(clouds):
        _, idx = KDTree(cloud, leafsize=16).query(cloud, k=k + 1)
        out[i] = idx[:, 1:]  # the first neighbour is the point itself (or a duplicate of it)
    return torch.from_numpy(out).to(points.device)


def dense_neighbour_indices(points, k: int):
    """`neighbour_indices` from the full (M, N, N) distances (its GPU path; on any device)."""
    import torch

    with torch.no_grad():
        dist = torch.cdist(points, points)
        dist.diagonal(dim1=1, dim2=2).fill_(float("inf"))  # not the point itself
        return dist.topk(min(int(k), points.shape[1] - 1), dim=-1, largest=False).indices
