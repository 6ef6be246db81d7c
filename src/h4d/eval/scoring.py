"""Per-window scores shared by the benchmark's tasks: the body metrics on a subset of
frames, and the mean over windows."""

from __future__ import annotations

import numpy as np
import torch

from h4d.eval.metrics import acceleration_error_mm, mpjpe_mm, pa_mpjpe_mm, pve_mm


def body_scores(
    naked: np.ndarray, keypoints: np.ndarray, true_naked, true_keypoints, frames: np.ndarray | None = None
) -> dict[str, float]:
    """One window: (T, V, 3) / (T, 45, 3) predictions and truths (arrays or tensors, same
    frame) -> PVE, MPJPE, PA-MPJPE on `frames` (all when None) and the acceleration error
    over the whole window (a scattered frame subset has no second difference)."""
    as_t = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float64)[None]  # noqa: E731
    naked, keypoints, true_naked, true_keypoints = map(as_t, (naked, keypoints, true_naked, true_keypoints))
    scored = slice(None) if frames is None else torch.as_tensor(np.asarray(frames), dtype=torch.long)
    return {
        "pve_mm": float(pve_mm(naked[:, scored], true_naked[:, scored])),
        "mpjpe_mm": float(mpjpe_mm(keypoints[:, scored], true_keypoints[:, scored])),
        "pa_mpjpe_mm": float(pa_mpjpe_mm(keypoints[:, scored], true_keypoints[:, scored])),
        "accel_error_mm": float(acceleration_error_mm(keypoints, true_keypoints)),
    }


def mean_scores(rows: list[dict[str, float]]) -> dict[str, float]:
    """Windows averaged; `windows` counts them."""
    if not rows:
        return {"windows": 0}
    out = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if isinstance(rows[0][k], (int, float))}
    out["windows"] = len(rows)
    return out
