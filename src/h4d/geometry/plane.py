"""Planes in point clouds: a robust (RANSAC) fit, refined by least squares on its inliers.

    plane = fit_plane(points (N, 3), threshold=0.02, seed=0)       # the plane with most inliers
    plane = fit_plane(points, near_normal=(0, 1, 0), max_angle_deg=30)  # a floor when up is known
    distance = plane.distance(points)                               # (N,) signed, metres

A room seen by depth cameras is mostly planes (floor, walls, table tops); each is found as the
plane that the most points lie within `threshold` of, from random triples, then refit to all
of its inliers by the smallest principal axis (the least-squares plane). Seeded: the same
points give the same plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h4d.errors import InputError


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray  # (3,) unit
    offset: float  # the plane is normal . x + offset = 0
    inliers: int  # points within the threshold when it was fitted

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) -> (N,) signed distance, positive on the normal's side."""
        return np.asarray(points, np.float64) @ self.normal + self.offset

    def flipped(self) -> "Plane":
        return Plane(-self.normal, -self.offset, self.inliers)


def _refit(points: np.ndarray) -> tuple[np.ndarray, float]:
    centre = points.mean(0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[-1] / np.linalg.norm(vt[-1])
    return normal, float(-normal @ centre)


def fit_plane(
    points: np.ndarray,
    threshold: float = 0.02,
    iterations: int = 300,
    seed: int = 0,
    near_normal=None,
    max_angle_deg: float = 90.0,
    max_points: int = 50_000,
) -> Plane | None:
    """The plane with the most points within `threshold` m (None when no triple gives one
    with at least 3 inliers). `near_normal` (3,) keeps only planes whose normal is within
    `max_angle_deg` of it (either sign; the result's normal then points along it).
    The search scores at most `max_points` random points; the refit uses all inliers."""
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"plane fit needs (N, 3) points, got {points.shape}")
    if not np.isfinite(points).all():
        raise InputError("plane fit: the points contain NaN or infinite values")
    if len(points) < 3:
        return None
    if threshold <= 0 or iterations < 1:
        raise InputError(f"plane fit needs threshold > 0 and iterations >= 1, got {threshold}, {iterations}")
    rng = np.random.default_rng(seed)
    sample = points if len(points) <= max_points else points[rng.choice(len(points), max_points, replace=False)]
    axis = None
    if near_normal is not None:
        axis = np.asarray(near_normal, np.float64).reshape(3)
        axis = axis / np.linalg.norm(axis)
    min_cos = np.cos(np.radians(max_angle_deg))
    best_count, best = 0, None
    triples = rng.integers(0, len(sample), size=(iterations, 3))
    for i, j, k in triples:
        normal = np.cross(sample[j] - sample[i], sample[k] - sample[i])
        norm = np.linalg.norm(normal)
        if norm < 1e-9:
            continue  # collinear
        normal /= norm
        if axis is not None and abs(normal @ axis) < min_cos:
            continue
        count = int((np.abs(sample @ normal - normal @ sample[i]) < threshold).sum())
        if count > best_count:
            best_count, best = count, (normal, float(-normal @ sample[i]))
    if best is None:
        return None
    normal, offset = best
    for _ in range(2):  # least squares on the inliers of all points, twice (the set moves a little)
        inliers = np.abs(points @ normal + offset) < threshold
        if inliers.sum() < 3:
            break
        refit_normal, refit_offset = _refit(points[inliers])
        if axis is not None and abs(refit_normal @ axis) < min_cos:
            break  # the refit left the allowed cone: keep the sampled plane
        if refit_normal @ normal < 0:
            refit_normal, refit_offset = -refit_normal, -refit_offset
        normal, offset = refit_normal, refit_offset
    plane = Plane(normal, offset, int((np.abs(points @ normal + offset) < threshold).sum()))
    if axis is not None and plane.normal @ axis < 0:
        plane = plane.flipped()
    return plane
