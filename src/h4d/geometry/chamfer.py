"""Chamfer distances between point sets, through KD-tree nearest neighbours (h4d.geometry.knn).

`chamfer_scores` is the evaluation metric (REFERENCE.md, Occupancy Networks' convention):
accuracy = mean distance from the prediction to the ground truth, completeness = mean
distance from the ground truth to the prediction, Chamfer-L1 = (acc + comp) / 2 and
Chamfer-L2 = (acc2 + comp2) / 2 with squared distances.

`chamfer_loss` is the fitting term: differentiable in the predicted points (the neighbour
indices are constants of each iteration, as in every Chamfer implementation), squared
distances, either direction or both.
"""

from __future__ import annotations

import numpy as np
import torch

from h4d.errors import InputError
from h4d.geometry.knn import KDTrees, nearest


def chamfer_scores(predicted, target) -> dict[str, float]:
    """predicted (N, 3), target (M, 3) -> accuracy, completeness (mean distances), chamfer_l1
    and chamfer_l2, in the points' unit (squared unit for l2)."""
    to_target, _ = nearest(predicted, target)  # float64 distances (scipy's KD-tree computes in float64)
    to_predicted, _ = nearest(target, predicted)
    return {
        "accuracy": float(to_target.mean()),
        "completeness": float(to_predicted.mean()),
        "chamfer_l1": float(0.5 * (to_target.mean() + to_predicted.mean())),
        "chamfer_l2": float(0.5 * (np.square(to_target).mean() + np.square(to_predicted).mean())),
    }


def chamfer_loss(
    predicted: torch.Tensor,
    observed: KDTrees,
    frames: list[int] | torch.Tensor,
    predicted_to_observed: bool = True,
    observed_to_predicted: bool = True,
) -> torch.Tensor:
    """Mean squared nearest-neighbour distances between predicted points (F, N, 3) (with
    gradients) and the observed frames `frames` (F indices into `observed`) -> (F,) per frame.

    `predicted_to_observed` pulls every predicted point to the data (it must be off for partial
    observations: a depth image sees half the body); `observed_to_predicted` pulls the surface
    onto every observed point (the one-directional term for partial input)."""
    frames = [int(f) for f in frames]
    if predicted.ndim != 3 or predicted.shape[0] != len(frames) or predicted.shape[-1] != 3:
        raise InputError(f"predicted points must be ({len(frames)}, N, 3), got {tuple(predicted.shape)}")
    if not (predicted_to_observed or observed_to_predicted):
        raise InputError("chamfer_loss needs at least one direction")
    detached = predicted.detach().cpu().numpy()  # one transfer; the KD-tree queries cast it to float32
    losses = []
    for i, frame in enumerate(frames):
        loss = predicted.new_zeros(())
        # (M, 3) in the prediction's dtype and device; no copy when they are the stored float32 on the CPU
        obs = torch.as_tensor(observed.points[frame], dtype=predicted.dtype, device=predicted.device)
        if predicted_to_observed:
            _, idx = observed.query(frame, detached[i])
            loss = loss + _mean_squared_distance(predicted[i], obs[torch.from_numpy(idx)])
        if observed_to_predicted:
            _, idx = nearest(observed.points[frame], detached[i])
            loss = loss + _mean_squared_distance(obs, predicted[i][torch.from_numpy(idx)])
        losses.append(loss)
    return torch.stack(losses)


def _mean_squared_distance(points: torch.Tensor, matches: torch.Tensor) -> torch.Tensor:
    """points (N, 3), their matched points (N, 3) -> the mean over N of the squared distance.
    (A CPU index tensor indexes a tensor on any device, so the indices are not moved.)"""
    return (points - matches).square().sum() / len(points)
