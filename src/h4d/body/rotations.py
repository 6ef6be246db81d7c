"""Every rotation helper of h4d, in one module.

Conversions between axis-angle, rotation matrices, quaternions (w, x, y, z) and the 6D
representation are written once, in torch (batched over leading dimensions, float32 or
float64, differentiable); called with numpy arrays they compute in float64 and return
numpy. The rest (Euler angles, aligning directions, Kabsch, slerp, unwrapping axis-angle
over time) is numpy, for motion import.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def _numpy_or_torch(function, value):
    """Run a torch rotation function on a tensor, or on an array in float64 (array back)."""
    if isinstance(value, torch.Tensor):
        return function(value)
    return function(torch.from_numpy(np.ascontiguousarray(value, dtype=np.float64))).numpy()


def axis_angle_to_matrix(axis_angle):
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices (Rodrigues), tensor or array."""
    return _numpy_or_torch(_axis_angle_to_matrix, axis_angle)


def matrix_to_axis_angle(matrix):
    """(..., 3, 3) -> (..., 3) axis-angle with angle in [0, pi], tensor or array."""
    return _numpy_or_torch(_matrix_to_axis_angle, matrix)


def matrix_to_quaternion(matrix):
    """(..., 3, 3) -> (..., 4) unit quaternions (w, x, y, z) with w >= 0, tensor or array."""
    return _numpy_or_torch(_matrix_to_quaternion, matrix)


def _axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: (..., 3) axis-angle -> (..., 3, 3) rotation matrices.

    Uses a Taylor expansion near zero so the gradient at the identity is exact (SMPL's
    own code adds 1e-8 to the angle, which biases small rotations).
    """
    theta2 = (axis_angle * axis_angle).sum(-1, keepdim=True)  # (..., 1)
    small = theta2 < 1e-12
    theta2_safe = torch.where(small, torch.ones_like(theta2), theta2)
    theta = theta2_safe.sqrt()
    # sin(t)/t and (1-cos(t))/t^2, with series near 0.
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / theta2_safe)
    x, y, z = axis_angle.unbind(-1)
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*axis_angle.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device)
    return eye + a[..., None] * skew + b[..., None] * (skew @ skew)


def rotation_6d_to_matrix(rot6d: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3): Zhou et al.'s continuous representation (CVPR 2019).

    The two 3-vectors are the first two columns before Gram-Schmidt; the third is their
    cross product. Every rotation has a neighbourhood of 6D values, unlike axis-angle at pi.
    """
    a1, a2 = rot6d[..., :3], rot6d[..., 3:]
    b1 = F.normalize(a1, dim=-1)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def _matrix_to_axis_angle(matrix: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle with angle in [0, pi].

    Goes through unit quaternions, which is stable for every angle including pi.
    """
    return quaternion_to_axis_angle(_matrix_to_quaternion(matrix))


def _matrix_to_quaternion(matrix: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 4) unit quaternions (w, x, y, z) with w >= 0."""
    m = matrix
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Four candidate solutions; pick per element the one with the largest denominator.
    q_abs = torch.sqrt(
        torch.clamp(
            torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], dim=-1),
            min=1e-12,  # not 0: sqrt's gradient at 0 is infinite (NaN through the unused candidates)
        )
    )
    r21_12 = m[..., 2, 1] - m[..., 1, 2]
    r02_20 = m[..., 0, 2] - m[..., 2, 0]
    r10_01 = m[..., 1, 0] - m[..., 0, 1]
    r10p01 = m[..., 1, 0] + m[..., 0, 1]
    r02p20 = m[..., 0, 2] + m[..., 2, 0]
    r21p12 = m[..., 2, 1] + m[..., 1, 2]
    candidates = torch.stack(
        [
            torch.stack([q_abs[..., 0] ** 2, r21_12, r02_20, r10_01], dim=-1),
            torch.stack([r21_12, q_abs[..., 1] ** 2, r10p01, r02p20], dim=-1),
            torch.stack([r02_20, r10p01, q_abs[..., 2] ** 2, r21p12], dim=-1),
            torch.stack([r10_01, r02p20, r21p12, q_abs[..., 3] ** 2], dim=-1),
        ],
        dim=-2,
    )
    # each candidate row is its quaternion times 2 |q_i|: the normalisation below removes it
    best = q_abs.argmax(dim=-1)
    quat = torch.gather(candidates, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    quat = F.normalize(quat, dim=-1)
    return torch.where(quat[..., :1] < 0, -quat, quat)


def quaternion_to_axis_angle(quat: torch.Tensor) -> torch.Tensor:
    """(..., 4) quaternions (w, x, y, z) -> (..., 3) axis-angle."""
    quat = torch.where(quat[..., :1] < 0, -quat, quat)
    xyz = quat[..., 1:]
    sin_half = xyz.norm(dim=-1, keepdim=True)
    half = torch.atan2(sin_half, quat[..., :1])
    small = sin_half < 1e-6
    # angle/sin(angle/2) -> 2 as the angle -> 0
    scale = torch.where(
        small, 2.0 + (half * half) / 3.0, 2.0 * half / torch.where(small, torch.ones_like(sin_half), sin_half)
    )
    return xyz * scale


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


def quaternion_to_matrix(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z), any norm -> (..., 3, 3)."""
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = [
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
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


def unwrap_axis_angle(axis_angle):
    """Make axis-angle sequences (T, ..., 3) continuous over time, tensor or array.

    matrix_to_axis_angle returns angles in [0, pi], so a joint turning through pi jumps
    to the antipodal vector (e.g. a subject turning around). The same rotation is also
    a + 2 pi k a/|a| for any integer k; per frame this picks the representative closest
    to the previous frame. The LMM adds poses in axis-angle space, so its training
    deltas must not contain those jumps.
    """
    return _numpy_or_torch(_unwrap_axis_angle, axis_angle)


def _unwrap_axis_angle(axis_angle: torch.Tensor) -> torch.Tensor:
    out = [axis_angle[0]]
    for t in range(1, axis_angle.shape[0]):
        current, previous = axis_angle[t], out[-1]
        angle = current.norm(dim=-1, keepdim=True)
        prev_angle = previous.norm(dim=-1, keepdim=True)
        # a (near-)identity rotation has no axis of its own: continue along the previous one
        prev_axis = torch.where(prev_angle > 1e-8, previous / prev_angle.clamp_min(1e-12), torch.zeros_like(previous))
        axis = torch.where(angle > 1e-8, current / angle.clamp_min(1e-12), prev_axis)
        # the k minimising |a + 2 pi k axis - previous| is the rounding of the projection
        k = torch.round(((previous - current) * axis).sum(-1, keepdim=True).detach() / (2 * torch.pi))
        out.append(current + 2 * torch.pi * k * axis)
    return torch.stack(out)


def canonical_window(axis_angle):
    """Poses of a window (..., T, 72) with frame 0 in the canonical range (angles <= pi)
    and later frames continuous from it: the form the LMM's deltas `pose_t - pose_0`
    and the initial-pose code c_p (a regression target near the canonical range) assume.
    Tensor or array (an array keeps its dtype)."""
    if isinstance(axis_angle, torch.Tensor):
        return _canonical_window(axis_angle)
    return _numpy_or_torch(_canonical_window, axis_angle).astype(np.asarray(axis_angle).dtype)


def _canonical_window(axis_angle: torch.Tensor) -> torch.Tensor:
    shape = axis_angle.shape
    aa = axis_angle.reshape(*shape[:-1], -1, 3)
    angle = aa.norm(dim=-1, keepdim=True)
    axis = torch.where(angle > 1e-8, aa / angle.clamp_min(1e-12), torch.zeros_like(aa))
    wrapped = torch.remainder(angle + torch.pi, 2 * torch.pi) - torch.pi  # same rotation, angle in [-pi, pi)
    time_first = torch.movedim(axis * wrapped, -3, 0)  # (T, ..., J, 3)
    return torch.movedim(_unwrap_axis_angle(time_first), 0, -3).reshape(shape)


def yaw_matrices(angles: torch.Tensor) -> torch.Tensor:
    """(B,) angles (rad) -> (B, 3, 3) rotations about +Y (the body's up)."""
    c, s = torch.cos(angles), torch.sin(angles)
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    return torch.stack([c, zero, s, zero, one, zero, -s, zero, c], dim=-1).reshape(-1, 3, 3)
