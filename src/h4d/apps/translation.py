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
    from h4d.clothing.surface import vertex_areas, vertex_normals
    from h4d.geometry.visibility import visible_points

    vertices64 = vertices.detach().double().cpu().numpy()
    viewpoints = viewpoint_array(viewpoints, vertices64.shape[0])
    faces64 = faces.long().cpu().numpy()
    out = np.zeros((len(vertices64), 3))
    for t, verts in enumerate(vertices64):
        normals, areas = vertex_normals(verts, faces64), vertex_areas(verts, faces64)
        weights = np.zeros(len(verts))
        for viewpoint in viewpoints[t]:
            ray = viewpoint - verts
            distance = np.linalg.norm(ray, axis=1).clip(1e-6)
            facing = np.einsum("ij,ij->i", normals, ray) / distance
            seen = visible_points(verts, viewpoint) & (facing > 0)
            weights += np.where(seen, areas * facing / distance**2, 0.0)
        if weights.sum() > 0:
            out[t] = (weights[:, None] * verts).sum(0) / weights.sum()
        else:  # nothing seen: the whole surface's centroid
            out[t] = surface_centroids(torch.from_numpy(verts), torch.from_numpy(faces64)).numpy()
    return torch.from_numpy(out)


# Cameras all round the person (no gap wider than this between their headings, seen from the
# person) record a whole cloud, which the whole-cloud estimator reads better than the one-sided
# one (4 cameras with a room, RESULTS.md "Depth recordings with a room").
SURROUND_GAP_DEG = 150.0  # three cameras evenly round (120) surround, two opposite ones (180) not


def largest_camera_gaps(centres: np.ndarray, viewpoints: np.ndarray) -> np.ndarray:
    """centres (T, 3) of the person, cameras at viewpoints (T, C, 3), Y up -> (T,) the widest
    angle (degrees) between the headings of neighbouring cameras about the vertical through
    each frame's centre: 360 for one camera, 90 for four evenly round."""
    offsets = np.asarray(viewpoints, np.float64) - np.asarray(centres, np.float64)[:, None]
    headings = np.sort(np.degrees(np.arctan2(offsets[..., 0], offsets[..., 2])), axis=1)  # (T, C)
    between = np.diff(headings, axis=1)
    wrap = 360.0 - (headings[:, -1] - headings[:, 0])
    return np.maximum(between.max(axis=1, initial=0.0), wrap)


def cameras_surround(centres: np.ndarray, viewpoints: np.ndarray, max_gap_deg: float = SURROUND_GAP_DEG) -> bool:
    """Whether the cameras surround the person over the window (the median frame's widest gap
    between camera headings at most `max_gap_deg`): their points are then a whole cloud."""
    return bool(np.median(largest_camera_gaps(centres, viewpoints)) <= max_gap_deg)


def viewpoint_array(viewpoints, num_frames: int) -> np.ndarray:
    """Camera positions per frame -> (T, C, 3) float64: an array, or a list whose entries are
    (C, 3) arrays or None for frames no camera recorded (frames to complete or predict), which
    take the cameras of the nearest frame that has them, as `fill_missing` does for points."""
    if not isinstance(viewpoints, np.ndarray) and any(v is None for v in viewpoints):
        given = [t for t, v in enumerate(viewpoints) if v is not None]
        if not given:
            raise InputError("viewpoints: no frame has a camera")
        viewpoints = [viewpoints[min(given, key=lambda g: abs(g - t))] for t in range(len(viewpoints))]
    array = np.asarray(viewpoints, np.float64)
    if array.ndim != 3 or array.shape[0] != num_frames or array.shape[2] != 3:
        raise InputError(f"viewpoints must be ({num_frames}, cameras, 3), got {array.shape}")
    return array
