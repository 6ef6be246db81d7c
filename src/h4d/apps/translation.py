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

from h4d.errors import InputError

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


def seen_surface_centroids(vertices: torch.Tensor, faces: torch.Tensor, viewpoints: np.ndarray) -> torch.Tensor:
    """(T, V, 3) meshes seen by depth cameras at `viewpoints` (T, C, 3), same frame -> (T, 3):
    where the points of those cameras' depth images average to on each mesh.

    A depth camera samples the surface once per pixel, so the density of its points per unit
    area is cos(angle to the view ray) / distance² over the part it sees, and nothing behind.
    One camera sees one side, whose centroid sits ~10 cm towards the camera from the whole
    surface's: comparing the points' mean with the whole surface's centroid (as for a full
    scan) would pull the body that far towards the camera. Visibility per vertex by hidden
    point removal (`h4d.geometry.visibility`); each vertex weighted by its share of the face
    areas. A frame whose cameras see no vertex falls back to the whole surface's centroid."""
    from h4d.geometry.visibility import visible_points

    vertices64 = vertices.detach().double().cpu().numpy()
    viewpoints = np.asarray(viewpoints, np.float64)
    if viewpoints.ndim != 3 or viewpoints.shape[0] != vertices64.shape[0] or viewpoints.shape[2] != 3:
        raise InputError(f"viewpoints must be ({vertices64.shape[0]}, C, 3), got {viewpoints.shape}")
    faces = faces.long().cpu().numpy()
    out = surface_centroids(vertices.detach().double().cpu(), torch.as_tensor(faces)).numpy()
    for t, verts in enumerate(vertices64):
        a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
        face_normals = np.cross(b - a, c - a)  # length = 2 x area
        normals = np.zeros_like(verts)
        areas = np.zeros(len(verts))
        for k in range(3):
            np.add.at(normals, faces[:, k], face_normals)
            np.add.at(areas, faces[:, k], np.linalg.norm(face_normals, axis=1) / 6.0)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True).clip(1e-12)
        weights = np.zeros(len(verts))
        for viewpoint in viewpoints[t]:
            ray = viewpoint - verts
            distance = np.linalg.norm(ray, axis=1).clip(1e-6)
            facing = np.einsum("ij,ij->i", normals, ray) / distance
            seen = visible_points(verts, viewpoint) & (facing > 0)
            weights += np.where(seen, areas * facing / distance**2, 0.0)
        if weights.sum() > 0:
            out[t] = (weights[:, None] * verts).sum(0) / weights.sum()
    return torch.from_numpy(out)
