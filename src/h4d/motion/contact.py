"""Foot contact from the source, and the root correction that keeps target feet planted.

Landmarks are the ankle and toe joints of each foot, the same on both sides: SMPL's
left/right ankle and foot joints (7, 8, 10, 11) and the source joints they map to. A
landmark is in contact in a source frame when the scaled source landmark is within
CONTACT_HEIGHT_M of its own lowest height in the clip (2nd percentile: that clip's floor
under that landmark) and moves horizontally slower than CONTACT_SPEED_MPS.

The retargeted body has other proportions than the source (leg segments, hip width,
foot length), so rotations copied joint by joint put its feet where the source's were
not, and a planted source foot slides on the target. `anchor_root` shifts the root
horizontally, per frame, so that the contact landmarks move like the scaled source
landmarks' steps (their mean when several are down), accumulated over the clip; it stays
constant while no foot is planted, so flight and swing keep the source's root motion.
"""

from __future__ import annotations

import numpy as np

CONTACT_HEIGHT_M = 0.03
CONTACT_SPEED_MPS = 0.30
FLOOR_PERCENTILE = 2.0


def horizontal_speed(points: np.ndarray, fps: float) -> np.ndarray:
    """(T, K, 3) -> (T, K) horizontal speed (m/s), central differences (one-sided at the ends)."""
    xz = points[..., [0, 2]]
    if len(xz) < 2:
        return np.zeros(points.shape[:-1])
    return np.linalg.norm(np.gradient(xz, axis=0), axis=-1) * fps


def landmark_heights(points: np.ndarray) -> np.ndarray:
    """(T, K, 3) -> (T, K): height above each landmark's own floor (2nd percentile)."""
    y = points[..., 1]
    return y - np.percentile(y, FLOOR_PERCENTILE, axis=0)


def source_contacts(source_landmarks: np.ndarray, fps: float) -> np.ndarray:
    """Scaled source landmarks (T, K, 3) -> contact mask (T, K)."""
    return (landmark_heights(source_landmarks) < CONTACT_HEIGHT_M) & (
        horizontal_speed(source_landmarks, fps) < CONTACT_SPEED_MPS
    )


def anchor_shift(target_landmarks: np.ndarray, source_landmarks: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """Horizontal root shift (T, 3) (y = 0) that removes the target's extra motion of the
    planted landmarks: for each step t -> t+1 where landmarks are in contact at both
    frames, the root moves by the mean of (source step - target step) over them; the shift
    is the running sum, so it is continuous and changes only while a foot is planted."""
    t = target_landmarks.shape[0]
    shift = np.zeros((t, 3))
    if t < 2:
        return shift
    both = contacts[1:] & contacts[:-1]  # (T-1, K)
    excess = np.diff(source_landmarks, axis=0) - np.diff(target_landmarks, axis=0)  # (T-1, K, 3)
    count = both.sum(axis=1)
    step = np.where(count[:, None] > 0, (excess * both[..., None]).sum(axis=1) / np.maximum(count, 1)[:, None], 0.0)
    shift[1:, [0, 2]] = np.cumsum(step[:, [0, 2]], axis=0)
    return shift


def contact_metrics(
    target_landmarks: np.ndarray, source_landmarks: np.ndarray, fps: float, rest_heights: np.ndarray
) -> dict[str, float]:
    """Sliding and floating of the target's landmarks (T, K, 3) while the source's are in
    contact. rest_heights (K,): each target landmark's height above the sole when the foot
    stands flat. Returns contact_frac (of landmark-frames), slide_target / slide_source
    (mean horizontal speed in contact, m/s), slide_target_p95, height_p95 (|target
    landmark height above flat-foot height| in contact, m) and height_mean (signed)."""
    contacts = source_contacts(source_landmarks, fps)
    out = {"contact_frac": float(contacts.mean())}
    if not contacts.any():
        return {
            **out,
            "slide_target": np.nan,
            "slide_source": np.nan,
            "slide_target_p95": np.nan,
            "height_p95": np.nan,
            "height_mean": np.nan,
        }
    v_t = horizontal_speed(target_landmarks, fps)[contacts]
    v_s = horizontal_speed(source_landmarks, fps)[contacts]
    h_t = (target_landmarks[..., 1] - rest_heights)[contacts]
    return {
        **out,
        "slide_target": float(v_t.mean()),
        "slide_source": float(v_s.mean()),
        "slide_target_p95": float(np.percentile(v_t, 95)),
        "height_p95": float(np.percentile(np.abs(h_t), 95)),
        "height_mean": float(h_t.mean()),
    }
