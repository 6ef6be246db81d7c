"""Sequences of any length from the fixed 30-frame windows of the model.

`plan_windows` covers T frames with windows of W frames overlapping by `overlap` frames
(the last window is moved back to end at frame T); a sequence shorter than W is one window
whose frames beyond T are padding (copies of the last frame for the encoder, unobserved
for fitting). `blend_weights` cross-fades consecutive windows linearly over their shared
frames: a frame in an overlap gets weights k / (n + 1) and 1 - k / (n + 1) from the two
windows, so per-frame outputs (vertices, keypoints, translation) change continuously at
the seams; elsewhere a frame has one window.
"""

from __future__ import annotations

import numpy as np

from h4d.errors import InputError


def plan_windows(num_frames: int, window: int = 30, overlap: int = 10) -> list[int]:
    """Start frames of the windows covering `num_frames` frames."""
    if num_frames < 1:
        raise InputError("a sequence needs at least one frame")
    if not 0 <= overlap < window:
        raise InputError(f"window overlap must be in [0, {window - 1}], got {overlap}")
    if num_frames <= window:
        return [0]
    stride = window - overlap
    starts = list(range(0, num_frames - window + 1, stride))
    if starts[-1] + window < num_frames:
        starts.append(num_frames - window)
    return starts


def blend_weights(starts: list[int], num_frames: int, window: int = 30) -> np.ndarray:
    """(len(starts), num_frames) weights, each column summing to 1; window i is nonzero
    only on its own frames (padding frames beyond num_frames excluded)."""
    weights = np.zeros((len(starts), num_frames))
    for i, start in enumerate(starts):
        end = min(start + window, num_frames)
        ramp = np.ones(end - start)
        if i > 0:  # fade in over the frames shared with the previous window
            shared = starts[i - 1] + window - start
            if shared > 0:
                ramp[:shared] = np.arange(1, shared + 1) / (shared + 1)
        if i + 1 < len(starts):  # fade out over the frames shared with the next window
            shared = start + window - starts[i + 1]
            if shared > 0:
                ramp[end - start - shared :] = np.minimum(
                    ramp[end - start - shared :], np.arange(shared, 0, -1) / (shared + 1)
                )
        weights[i, start:end] = ramp
    total = weights.sum(0, keepdims=True)
    return weights / np.where(total > 0, total, 1.0)


def window_frames(frames: list, start: int, window: int = 30) -> tuple[list, np.ndarray]:
    """Frames [start, start + window) of a sequence, padded with copies of its last frame,
    and the (window,) mask of the real ones."""
    chosen = frames[start : start + window]
    real = np.zeros(window, bool)
    real[: len(chosen)] = True
    return chosen + [chosen[-1]] * (window - len(chosen)), real


def blend(per_window: list[np.ndarray], starts: list[int], num_frames: int, window: int = 30) -> np.ndarray:
    """Per-window arrays (window, ...) -> (num_frames, ...) cross-faded at the seams."""
    weights = blend_weights(starts, num_frames, window)
    out = np.zeros((num_frames, *per_window[0].shape[1:]), dtype=np.float64)
    for i, (start, values) in enumerate(zip(starts, per_window)):
        end = min(start + window, num_frames)
        w = weights[i, start:end].reshape(-1, *([1] * (values.ndim - 1)))
        out[start:end] += w * values[: end - start]
    return out.astype(per_window[0].dtype)
