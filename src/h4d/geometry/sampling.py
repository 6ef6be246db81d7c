"""Area-weighted surface sampling of batched triangle meshes (torch, seeded)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from h4d.errors import InputError


@dataclass
class SurfaceSamples:
    points: torch.Tensor        # (B, n, 3)
    face_ids: torch.Tensor      # (B, n) long, index into faces
    barycentrics: torch.Tensor  # (B, n, 3), weights of the face's three vertices


def face_areas(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """vertices (B, V, 3), faces (F, 3) -> areas (B, F)."""
    B, V, _ = vertices.shape
    # gather whole rows of a (V, 3, B) layout and work on contiguous coordinate planes:
    # several times faster on CPU than indexing (B, V, 3) with (F, 3)
    planes = vertices.permute(1, 2, 0).contiguous()
    v0 = planes.index_select(0, faces[:, 0])
    e1 = planes.index_select(0, faces[:, 1]) - v0  # (F, 3, B)
    e2 = planes.index_select(0, faces[:, 2]) - v0
    x1, y1, z1 = e1.unbind(1)
    x2, y2, z2 = e2.unbind(1)
    # in-place arithmetic: this function is memory-bound
    cx = (y1 * z2).sub_(z1 * y2)
    cy = (z1 * x2).sub_(x1 * z2)
    cz = (x1 * y2).sub_(y1 * x2)
    cross_sq = cx.square_().add_(cy.square_()).add_(cz.square_())
    return cross_sq.sqrt_().mul_(0.5).T.contiguous()


def _check(vertices: torch.Tensor, faces: torch.Tensor, n: int) -> None:
    if vertices.ndim != 3 or vertices.shape[-1] != 3:
        raise InputError(f"vertices must be (B, V, 3), got {tuple(vertices.shape)}", "vertices")
    if faces.ndim != 2 or faces.shape[-1] != 3 or faces.shape[0] == 0:
        raise InputError(f"faces must be (F, 3) with F > 0, got {tuple(faces.shape)}", "faces")
    if n <= 0:
        raise InputError(f"number of points must be positive, got {n}", "n")
    if faces.min() < 0 or faces.max() >= vertices.shape[1]:
        raise InputError(
            f"face indices out of range [0, {vertices.shape[1]}): min {int(faces.min())}, max {int(faces.max())}",
            "faces",
        )
    if not torch.isfinite(vertices).all():
        raise InputError("vertices contain NaN or infinite values", "vertices")


def sample_surface_full(
    vertices: torch.Tensor,
    faces: torch.Tensor,
    n: int,
    generator: torch.Generator | None = None,
) -> SurfaceSamples:
    """Draw n points per mesh, uniformly with respect to surface area.

    vertices (B, V, 3) share one topology faces (F, 3). Differentiable with respect to
    `vertices` (the face choice and barycentrics are constants).
    """
    faces = faces.to(device=vertices.device, dtype=torch.long)
    _check(vertices, faces, n)
    B = vertices.shape[0]
    with torch.no_grad():
        areas = face_areas(vertices.detach(), faces)  # (B, F)
        # inverse-CDF on the cumulative area: cheaper than torch.multinomial for large n
        cdf = torch.cumsum(areas.double(), dim=1)
        total = cdf[:, -1:]
        if (total <= 0).any():
            raise InputError("mesh has zero surface area", "vertices")
        # sorted uniforms from normalised exponential spacings: searchsorted on sorted
        # queries is ~2x faster, and a per-row permutation restores an iid order
        spacings = torch.rand(B, n + 1, generator=generator, dtype=cdf.dtype, device=vertices.device)
        spacings = torch.cumsum(spacings.neg_().log1p_().neg_(), dim=1)  # -log(1-u): finite for u in [0, 1)
        sorted_draws = spacings[:, :-1] * (total / spacings[:, -1:])
        face_ids = torch.searchsorted(cdf, sorted_draws, right=True).clamp_(max=faces.shape[0] - 1)
        order = torch.stack([torch.randperm(n, generator=generator, device=vertices.device) for _ in range(B)])
        face_ids = torch.gather(face_ids, 1, order)
        uv = torch.rand(B, n, 2, generator=generator, dtype=vertices.dtype, device=vertices.device)
        # fold the unit square onto the triangle u + v <= 1 (keeps the density uniform)
        outside = uv.sum(-1, keepdim=True) > 1
        uv = torch.where(outside, 1 - uv, uv)
        bary = torch.cat([1 - uv.sum(-1, keepdim=True), uv], dim=-1)  # (B, n, 3)
    V = vertices.shape[1]
    corner_ids = faces[face_ids] + (torch.arange(B, device=vertices.device) * V)[:, None, None]
    corners = vertices.reshape(B * V, 3).index_select(0, corner_ids.reshape(-1)).view(B, n, 3, 3)
    points = (bary.unsqueeze(-2) @ corners).squeeze(-2)
    return SurfaceSamples(points=points, face_ids=face_ids, barycentrics=bary)


def sample_surface(
    vertices: torch.Tensor,
    faces: torch.Tensor,
    n: int,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Area-weighted points on each mesh: vertices (B, V, 3), faces (F, 3) -> (B, n, 3)."""
    return sample_surface_full(vertices, faces, n, generator).points
