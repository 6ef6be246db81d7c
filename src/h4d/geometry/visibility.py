"""Which points of a cloud a viewpoint sees, from the points alone (hidden point removal).

    seen = visible_points(points, camera_position)     # (N,) bool

Katz, Tal and Basri, "Direct visibility of point sets" (SIGGRAPH 2007): flip every point
about a sphere centred on the viewpoint (p -> p + 2 (R - |p|) p / |p|, points relative to the
viewpoint) and take the convex hull of the flipped points with the viewpoint; the points on
the hull are the visible ones. The radius R = max |p| · 10^exponent sets how far round a
curved surface the view reaches: larger sees more. No mesh is needed, so it runs on the
frame cache's stored points (a one-camera view of a training frame, `FrameAugment.view`).
The default exponent was chosen against ray casting on clothed bodies
(`scripts/calibrate_visibility.py`, `docs/results/visibility_calibration.json`: on 40
clothed training frames, precision 0.91 and recall 0.85 of the seen points, 36.9 % seen against
39.3 % by ray casting; exponent 1.5 sees 29 %, 2.5 sees 47 %).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from h4d.errors import InputError

EXPONENT = 2.0


def visible_points(points: np.ndarray, viewpoint: np.ndarray, exponent: float = EXPONENT) -> np.ndarray:
    """points (N, 3), viewpoint (3,) -> (N,) bool: the points the viewpoint sees."""
    points = np.asarray(points, np.float64)
    viewpoint = np.asarray(viewpoint, np.float64).reshape(3)
    if points.ndim != 2 or points.shape[1] != 3 or not np.isfinite(points).all() or not np.isfinite(viewpoint).all():
        raise InputError(f"visible_points needs finite points (N, 3) and a viewpoint (3,), got {points.shape}")
    relative = points - viewpoint
    norm = np.linalg.norm(relative, axis=1, keepdims=True)
    if len(points) < 4 or norm.min() <= 0:
        return norm[:, 0] > 0  # too few for a hull (or a point at the viewpoint): all seen
    radius = norm.max() * 10.0**exponent
    flipped = relative + 2.0 * (radius - norm) * relative / norm
    try:
        hull = ConvexHull(np.vstack([flipped, np.zeros((1, 3))]))
    except QhullError:  # a flat or degenerate cloud: nothing hides anything
        return np.ones(len(points), bool)
    seen = np.zeros(len(points) + 1, bool)
    seen[hull.vertices] = True
    return seen[:-1]
