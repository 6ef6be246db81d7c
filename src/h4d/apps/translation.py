"""Translation: the network sees points with the global translation removed (PROTOCOL.md:
points = v_posed - transl), which a user's scan does not have.

Each frame is first centred by the mean of its points (a documented statistic: for points
sampled uniformly on the surface it estimates the surface centroid). The decoded clothed
surface has its own centroid in the network's frame, so the translation that puts it back
is t = mean(points) - centroid(predicted surface); the points minus t are the network's
input frame, and encoding again from there closes the gap between "centred by the mean"
and "translation removed" (`ENCODE_PASSES` rounds; RESULTS.md measures what the unknown
translation costs).
"""

from __future__ import annotations

import numpy as np
import torch

ENCODE_PASSES = 3  # encode, estimate t, re-encode: the estimate settles within ~1 mm by the third


def point_centres(frames: list[np.ndarray]) -> np.ndarray:
    """(T, 3) mean of each frame's points."""
    return np.stack([np.asarray(f, dtype=np.float64).mean(0) for f in frames])


def surface_centroids(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """(..., V, 3) meshes -> (..., 3) area-weighted centroids of their surfaces (exact, the
    expectation of uniform surface samples)."""
    faces = faces.long()
    a, b, c = vertices[..., faces[:, 0], :], vertices[..., faces[:, 1], :], vertices[..., faces[:, 2], :]
    areas = 0.5 * torch.linalg.cross(b - a, c - a).norm(dim=-1, keepdim=True)  # (..., F, 1)
    centres = (a + b + c) / 3.0
    return (areas * centres).sum(-2) / areas.sum(-2).clamp_min(1e-12)
