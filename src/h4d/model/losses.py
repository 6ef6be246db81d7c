"""H4D's training losses (supplementary Eq. 2-4):

    L = ls ||c_s - beta*||^2 + lr1 Lr(X_linear, Y_body) + lr2 Lr(X_motion, Y_body) + lr3 Lr(X_shape, Y_offset)

with Lr the per-vertex L1 norm averaged over frames and vertices. Stage 1 uses
ls = lr1 = 1; stage 2 ls = lr2 = 1, lr3 = 30 (`LossWeights.stage`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from h4d.errors import InputError
from h4d.model.config import LossWeights
from h4d.model.h4d import Codes, Decoded


@dataclass
class Targets:
    betas: torch.Tensor  # (B, 10) ground-truth shape
    vertices: torch.Tensor  # (B, T, V, 3) ground-truth naked body, translation removed
    offsets: torch.Tensor | None = None  # (B, T, V, 3) v_cano - minimal body, canonical pose


def vertex_l1(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B, T, V, 3) pair -> mean over frames and vertices of the per-vertex L1 norm (Eq. 2)."""
    if predicted.shape != target.shape:
        raise InputError(f"vertex L1: prediction {tuple(predicted.shape)} and target {tuple(target.shape)} differ")
    return (predicted - target).abs().sum(dim=-1).mean()


def shape_l2(c_s: torch.Tensor, betas: torch.Tensor) -> torch.Tensor:
    """||c_s - beta*||^2 per sequence (Eq. 3), averaged over the batch."""
    if c_s.shape != betas.shape:
        raise InputError(f"shape loss: c_s {tuple(c_s.shape)} and betas {tuple(betas.shape)} differ")
    return ((c_s - betas) ** 2).sum(dim=-1).mean()


def rotation_l2(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) pair -> mean squared Frobenius distance ||R - R*||_F^2 (= 4 (1 - cos angle))."""
    if predicted.shape != target.shape:
        raise InputError(f"rotation L2: prediction {tuple(predicted.shape)} and target {tuple(target.shape)} differ")
    return ((predicted - target) ** 2).sum(dim=(-1, -2)).mean()


def rest_surface_l1(shapedirs: torch.Tensor, c_s: torch.Tensor, betas: torch.Tensor) -> torch.Tensor:
    """Mean per-vertex L1 norm of the rest-pose surface difference (c_s - beta*) shapedirs:
    the shape error weighted by what each component does to the surface (metres).
    shapedirs (V, 3, S), c_s / betas (B, S)."""
    if c_s.shape != betas.shape or shapedirs.shape[-1] != c_s.shape[-1]:
        raise InputError(
            f"rest-surface loss: c_s {tuple(c_s.shape)}, betas {tuple(betas.shape)}, "
            f"shapedirs {tuple(shapedirs.shape)} do not fit"
        )
    difference = torch.einsum("vcs,bs->bvc", shapedirs, c_s - betas)
    return difference.abs().sum(dim=-1).mean()


def h4d_loss(codes: Codes, decoded: Decoded, targets: Targets, weights: LossWeights) -> dict[str, torch.Tensor]:
    """Weighted terms and their sum under "total"; terms with weight 0 are not computed."""
    terms: dict[str, torch.Tensor] = {}
    if weights.shape:
        terms["shape"] = shape_l2(codes.c_s, targets.betas)
    if weights.lmm_vertices:
        if decoded.vertices_lmm is None:
            raise InputError("the LMM-body loss needs decode(..., with_lmm_body=True) in stage 2")
        terms["lmm_vertices"] = vertex_l1(decoded.vertices_lmm, targets.vertices)
    if weights.motion_vertices:
        terms["motion_vertices"] = vertex_l1(decoded.vertices_naked, targets.vertices)
    if weights.offsets:
        if decoded.offsets is None or targets.offsets is None:
            raise InputError("the offset loss needs predicted offsets (stage 2, Shape-Comp on) and target offsets")
        terms["offsets"] = vertex_l1(decoded.offsets, targets.offsets)
    if not terms:
        raise InputError("every loss weight is zero")
    total = sum(getattr(weights, name) * value for name, value in terms.items())
    return {**terms, "total": total}
