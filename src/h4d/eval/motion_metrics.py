"""Motion metrics beyond PVE / MPJPE (h4d.train.metrics): PA-MPJPE and acceleration, in mm,
frames averaged per window (REFERENCE.md "Evaluation conventions")."""

from __future__ import annotations

import torch

from h4d.train.metrics import _check


def procrustes_align(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-frame similarity Procrustes: (..., K, 3) prediction moved onto the target with
    the best rotation, uniform scale and translation."""
    mu_p, mu_t = predicted.mean(-2, keepdim=True), target.mean(-2, keepdim=True)
    p, t = predicted - mu_p, target - mu_t
    cov = p.transpose(-1, -2) @ t  # (..., 3, 3)
    u, s, vh = torch.linalg.svd(cov)
    d = torch.sign(torch.linalg.det(u @ vh))  # no reflections
    flip = torch.ones_like(s)
    flip[..., -1] = d
    rotation = u @ torch.diag_embed(flip) @ vh  # maps p's frame onto t's: p @ R
    scale = (s * flip).sum(-1) / p.square().sum((-1, -2)).clamp_min(1e-12)
    return scale[..., None, None] * (p @ rotation) + mu_t


def pa_mpjpe_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B, T, K, 3) pair -> (B,) mean keypoint error after per-frame Procrustes."""
    _check(predicted, target, "PA-MPJPE")
    return (procrustes_align(predicted, target) - target).norm(dim=-1).mean(dim=(1, 2)) * 1000.0


def acceleration_mm(keypoints: torch.Tensor) -> torch.Tensor:
    """(B, T, K, 3) -> (B,) mean magnitude of the second finite difference (mm / frame²)."""
    accel = keypoints[:, 2:] - 2 * keypoints[:, 1:-1] + keypoints[:, :-2]
    return accel.norm(dim=-1).mean(dim=(1, 2)) * 1000.0


def acceleration_error_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B, T, K, 3) pair -> (B,) mean error of the second finite differences."""
    _check(predicted, target, "acceleration error")
    diff = predicted - target
    return acceleration_mm(diff)
