"""Resampling a motion to another frame rate: slerp for rotations, linear for translation."""

from __future__ import annotations

import numpy as np

from h4d.errors import InputError
from h4d.body.rotations import matrix_to_quaternion, quaternion_to_matrix, slerp


MAX_OUTPUT_FRAMES = 10_000_000  # ~93 hours at 30 fps


def sample_times(num_frames: int, fps_in: float, fps_out: float) -> np.ndarray:
    """Source-frame positions (fractional indices) of the output frames, from frame 0 to
    the last source frame at most."""
    if num_frames < 1:
        raise InputError("cannot resample an empty motion")
    if not (fps_in > 0 and fps_out > 0):
        raise InputError(f"frame rates must be positive (got {fps_in} -> {fps_out})")
    if not (np.isfinite(fps_in) and np.isfinite(fps_out)):
        raise InputError(f"frame rates must be finite (got {fps_in} -> {fps_out})")
    duration = (num_frames - 1) / fps_in
    frames_out = duration * fps_out + 1
    if frames_out > MAX_OUTPUT_FRAMES:  # bounded before anything is allocated
        raise InputError(
            f"{num_frames} frames at {fps_in:g} fps resampled to {fps_out:g} fps would be "
            f"{frames_out:.3g} frames (at most {MAX_OUTPUT_FRAMES:,}): check the frame rates"
        )
    count = int(np.floor(duration * fps_out + 1e-9)) + 1
    return np.arange(count) * (fps_in / fps_out)


def resample_rotations(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Rotations (T, ..., 3, 3) at fractional frame positions (T',) -> (T', ..., 3, 3)."""
    quats = matrix_to_quaternion(rotations)
    lo, hi, frac = _brackets(positions, rotations.shape[0])
    extra = (1,) * (quats.ndim - 2)
    out = slerp(quats[lo], quats[hi], frac.reshape(-1, *extra))
    return quaternion_to_matrix(out)


def resample_linear(values: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Values (T, ...) at fractional frame positions (T',) by linear interpolation."""
    lo, hi, frac = _brackets(positions, values.shape[0])
    f = frac.reshape(-1, *((1,) * (values.ndim - 1)))
    return values[lo] * (1.0 - f) + values[hi] * f


def resample(rotations: np.ndarray, trans: np.ndarray, fps_in: float, fps_out: float) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (T, J, 3, 3) and translation (T, 3) at fps_in -> the same at fps_out."""
    positions = sample_times(rotations.shape[0], fps_in, fps_out)
    if np.isclose(fps_in, fps_out):
        return rotations.copy(), trans.copy()
    return resample_rotations(rotations, positions), resample_linear(trans, positions)


def _brackets(positions: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo = np.clip(np.floor(positions + 1e-9).astype(np.int64), 0, n - 1)
    hi = np.minimum(lo + 1, n - 1)
    frac = np.clip(positions - lo, 0.0, 1.0)
    return lo, hi, frac
