"""Batched rotation helpers in numpy for motion import (float64 throughout).

Axis-angle conversion for the final 72-d poses goes through `h4d.body.lbs`, the shared
helper; this module holds what the body model has no use for: Euler angles, aligning
bone directions, and quaternion slerp.
"""

from __future__ import annotations

import numpy as np
import torch

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def axis_rotation(axis: str, angles_rad: np.ndarray) -> np.ndarray:
    """Rotation about one coordinate axis: angles (...,) -> (..., 3, 3)."""
    c, s = np.cos(angles_rad), np.sin(angles_rad)
    one, zero = np.ones_like(c), np.zeros_like(c)
    if axis == "x":
        rows = [one, zero, zero, zero, c, -s, zero, s, c]
    elif axis == "y":
        rows = [c, zero, s, zero, one, zero, -s, zero, c]
    elif axis == "z":
        rows = [c, -s, zero, s, c, zero, zero, zero, one]
    else:
        raise ValueError(f"unknown axis {axis!r}")
    return np.stack(rows, axis=-1).reshape(*np.shape(angles_rad), 3, 3)


def euler_to_matrix(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles (..., k) in degrees, `order` like "zxy" (k letters) -> (..., 3, 3).

    The result is R = R_order[0] @ R_order[1] @ ..., the BVH meaning of a channel list
    (and ASF's "axis XYZ" read right to left, see `asfamc`).
    """
    angles = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    out = np.broadcast_to(np.eye(3), (*angles.shape[:-1], 3, 3)).copy()
    for i, axis in enumerate(order.lower()):
        out = out @ axis_rotation(axis, angles[..., i])
    return out


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vectors u (..., 3) onto v (..., 3) -> (..., 3, 3)."""
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    cos = np.sum(u * v, axis=-1)
    skew = _skew(axis)
    # Rodrigues with k = u x v: R = I + K + K^2 / (1 + cos); singular only at cos = -1.
    denom = np.where(cos > -1 + 1e-9, 1.0 + cos, 1.0)
    rot = np.eye(3) + skew + (skew @ skew) / denom[..., None, None]
    opposite = cos <= -1 + 1e-9
    if np.any(opposite):
        # Half turn about any axis perpendicular to u.
        uo = u[opposite]
        helper = np.where(np.abs(uo[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        perp = np.cross(uo, helper)
        perp /= np.linalg.norm(perp, axis=-1, keepdims=True)
        rot[opposite] = 2.0 * perp[:, :, None] * perp[:, None, :] - np.eye(3)
    return rot


def kabsch(source_dirs: np.ndarray, target_dirs: np.ndarray) -> np.ndarray:
    """Rotation R (3, 3) minimising sum |R s_k - t_k|^2 over direction pairs (K, 3)."""
    if len(source_dirs) == 1:
        return rotation_between(source_dirs[0], target_dirs[0])
    s = source_dirs / np.linalg.norm(source_dirs, axis=-1, keepdims=True)
    t = target_dirs / np.linalg.norm(target_dirs, axis=-1, keepdims=True)
    u, _, vt = np.linalg.svd(t.T @ s)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between vectors a and b (..., 3)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def rotation_angle(matrix: np.ndarray) -> np.ndarray:
    """Rotation angle in degrees of (..., 3, 3) matrices."""
    trace = np.trace(matrix, axis1=-2, axis2=-1)
    return np.degrees(np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0)))


def matrix_to_axis_angle(matrix: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 3) axis-angle through the shared body helper."""
    from h4d.body.lbs import matrix_to_axis_angle as _to_aa

    return _to_aa(torch.from_numpy(np.ascontiguousarray(matrix, dtype=np.float64))).numpy()


def axis_angle_to_matrix(axis_angle: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) through the shared body helper."""
    from h4d.body.lbs import axis_angle_to_matrix as _to_m

    return _to_m(torch.from_numpy(np.ascontiguousarray(axis_angle, dtype=np.float64))).numpy()


def matrix_to_quaternion(matrix: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4) unit quaternions (w, x, y, z)."""
    from h4d.body.lbs import matrix_to_quaternion as _to_q

    return _to_q(torch.from_numpy(np.ascontiguousarray(matrix, dtype=np.float64))).numpy()


def quaternion_to_matrix(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z), any norm -> (..., 3, 3)."""
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]
    return np.stack(rows, axis=-1).reshape(*q.shape[:-1], 3, 3)


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit quaternions (..., 4) at fractions t (...,) in [0, 1]."""
    dot = np.sum(q0 * q1, axis=-1)
    # q and -q are the same rotation: take the short way round.
    q1 = np.where(dot[..., None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    near = sin < 1e-6
    safe = np.where(near, 1.0, sin)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(near, t, np.sin(t * theta) / safe)
    out = w0[..., None] * q0 + w1[..., None] * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = np.zeros_like(x)
    return np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(*v.shape[:-1], 3, 3)
