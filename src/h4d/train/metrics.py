"""Validation metrics in millimetres (REFERENCE.md "Evaluation conventions")."""

from __future__ import annotations

import torch

from h4d.errors import InputError

PELVIS = 0  # keypoint 0 is the SMPL pelvis joint


def pve_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-vertex error over the naked body, no alignment: (B, T, V, 3) pair -> (B,) mm,
    frames averaged per window."""
    _check(predicted, target, "PVE")
    return (predicted - target).norm(dim=-1).mean(dim=(1, 2)) * 1000.0


def mpjpe_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean keypoint error after subtracting each frame's pelvis: (B, T, K, 3) pair -> (B,) mm."""
    _check(predicted, target, "MPJPE")
    pred = predicted - predicted[:, :, PELVIS : PELVIS + 1]
    true = target - target[:, :, PELVIS : PELVIS + 1]
    return (pred - true).norm(dim=-1).mean(dim=(1, 2)) * 1000.0


def offsets_l1_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean per-vertex L1 norm of canonical-offset errors: (B, F, V, 3) pair -> (B,) mm."""
    _check(predicted, target, "offset error")
    return (predicted - target).abs().sum(dim=-1).mean(dim=(1, 2)) * 1000.0


def _check(predicted: torch.Tensor, target: torch.Tensor, name: str) -> None:
    if predicted.shape != target.shape or predicted.ndim != 4 or predicted.shape[-1] != 3:
        raise InputError(f"{name}: prediction {tuple(predicted.shape)} and target {tuple(target.shape)} must be equal (B, T, K, 3)")
