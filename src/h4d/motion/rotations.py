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


def unwrap_axis_angle(axis_angle: np.ndarray) -> np.ndarray:
    """Make axis-angle sequences (T, ..., 3) continuous over time.

    matrix_to_axis_angle returns angles in [0, pi], so a joint turning through pi jumps
    to the antipodal vector (e.g. a subject turning around). The same rotation is also
    a + 2 pi k a/|a| for any integer k; per frame this picks the representative closest
    to the previous frame. The LMM adds poses in axis-angle space, so its training
    deltas must not contain those jumps.
    """
    out = np.array(axis_angle, dtype=np.float64, copy=True)
    for t in range(1, len(out)):
        current, previous = out[t], out[t - 1]
        angle = np.linalg.norm(current, axis=-1, keepdims=True)
        prev_angle = np.linalg.norm(previous, axis=-1, keepdims=True)
        # a (near-)identity rotation has no axis of its own: continue along the previous one
        prev_axis = np.divide(previous, prev_angle, out=np.zeros_like(previous), where=prev_angle > 1e-8)
        axis = np.where(angle > 1e-8, current / np.maximum(angle, 1e-12), prev_axis)
        # the k minimising |a + 2 pi k axis - previous| is the rounding of the projection
        k = np.round(((previous - current) * axis).sum(-1, keepdims=True) / (2 * np.pi))
        out[t] = current + 2 * np.pi * k * axis
    return out


def canonical_window(axis_angle: np.ndarray) -> np.ndarray:
    """Poses of a window (..., T, 72) with frame 0 in the canonical range (angles <= pi)
    and later frames continuous from it: the form the LMM's deltas `pose_t - pose_0`
    and the initial-pose code c_p (a regression target near the canonical range) assume."""
    shape = axis_angle.shape
    aa = np.asarray(axis_angle, dtype=np.float64).reshape(*shape[:-1], -1, 3)
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    axis = np.divide(aa, angle, out=np.zeros_like(aa), where=angle > 1e-8)
    wrapped = np.remainder(angle + np.pi, 2 * np.pi) - np.pi  # same rotation, angle in [-pi, pi)
    canonical = axis * wrapped
    time_first = np.moveaxis(canonical, -3, 0)  # (T, ..., J, 3)
    return np.moveaxis(unwrap_axis_angle(time_first), 0, -3).reshape(shape).astype(axis_angle.dtype)
