"""Area-weighted surface sampling of batched triangle meshes (torch, seeded, exact).

A window of B frames shares one topology and its face areas change little between
frames, so the face choice is drawn for the whole batch at once: candidates come from
one proposal over faces, q(f) = max_b area_b(f), through a Walker alias table (O(1) per
draw, no search), and frame b keeps a candidate with probability area_b(f) / q(f) <= 1.
Rejection makes each frame's accepted faces exactly iid with probability
area_b(f) / sum(area_b), in random order (no sort or shuffle); the expected number of
candidates per frame is n * sum(q) / sum(area_b), a few percent above n for real motion.
Batches of unrelated meshes (acceptance below MIN_ACCEPTANCE) fall back to an exact
inverse-CDF search per row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from h4d.errors import InputError


@dataclass
class SurfaceSamples:
    points: torch.Tensor  # (B, n, 3)
    face_ids: torch.Tensor  # (B, n) long, index into faces
    barycentrics: torch.Tensor  # (B, n, 3), weights of the face's three vertices


MIN_ACCEPTANCE = 0.5  # below this shared-proposal acceptance, draw_faces searches per row


def face_areas(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """vertices (B, V, 3), faces (F, 3) -> areas (B, F)."""
    # coordinate planes (3, V, B): each gather copies whole rows of B values and the
    # arithmetic runs on contiguous (F, B) planes, several times faster on CPU than
    # indexing (B, V, 3) with (F, 3). Free when `vertices` is already a view of planes.
    x, y, z = vertices.permute(2, 1, 0).contiguous()
    corner = [faces[:, k] for k in range(3)]
    x0, y0, z0 = (p.index_select(0, corner[0]) for p in (x, y, z))
    x1, y1, z1 = (p.index_select(0, corner[1]).sub_(p0) for p, p0 in ((x, x0), (y, y0), (z, z0)))
    x2, y2, z2 = (p.index_select(0, corner[2]).sub_(p0) for p, p0 in ((x, x0), (y, y0), (z, z0)))
    # in-place arithmetic: this function is memory-bound
    cx = torch.addcmul(y1 * z2, z1, y2, value=-1)
    cy = torch.addcmul(z1 * x2, x1, z2, value=-1)
    cz = torch.addcmul(x1 * y2, y1, x2, value=-1)
    cross_sq = cx.mul_(cx).addcmul_(cy, cy).addcmul_(cz, cz)
    return cross_sq.sqrt_().mul_(0.5).T


def alias_table(weights: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Walker alias table of a discrete distribution, built without a sequential loop.

    weights (F,) >= 0 with a positive sum -> keep (F,) float64, alias (F,) long: draw a
    bucket k uniformly and a uniform u; the sample is k if u < keep[k], else alias[k].

    This is the sweeping construction (Vose's pairing with lights and heavies each taken
    in index order) written with prefix sums: with scaled weights w (mean 1), lights
    (w < 1) need d = 1 - w, heavies give e = w - 1. In "excess" coordinates light k
    starts at D[k] = d_0 + ... + d_(k-1) and is served by the heavy whose cumulative
    excess E first reaches D[k]; heavy m keeps serving until the lights' running total
    passes E[m], then keeps its residual E[m] + 1 - D[j] and is topped up by heavy m+1.
    """
    w = weights.double() * (weights.numel() / weights.double().sum())
    keep = torch.ones_like(w)
    alias = torch.arange(w.numel(), device=w.device)
    light = w < 1
    lights, heavies = light.nonzero().squeeze(1), (~light).nonzero().squeeze(1)
    if heavies.numel() == 0 or lights.numel() == 0:  # uniform up to rounding
        return keep, alias
    deficit_starts = torch.cat([w.new_zeros(1), torch.cumsum(1 - w[lights], 0)])  # (a+1,)
    excess_ends = torch.cumsum(w[heavies] - 1, 0)  # (b,)
    last = heavies.numel() - 1
    server = torch.searchsorted(excess_ends, deficit_starts[:-1], right=False).clamp_(max=last)
    keep[lights] = w[lights]
    alias[lights] = heavies[server]
    # heavy m is exhausted at the end of the first light whose running deficit passes E[m]
    j = torch.searchsorted(deficit_starts, excess_ends, right=True)
    exhausted = j < deficit_starts.numel()
    residual = (excess_ends + 1 - deficit_starts[j.clamp(max=deficit_starts.numel() - 1)]).clamp_(0, 1)
    keep[heavies] = torch.where(exhausted, residual, torch.ones_like(residual))
    following = heavies[(torch.arange(heavies.numel(), device=w.device) + 1).clamp_(max=last)]
    alias[heavies] = torch.where(exhausted, following, heavies)
    return keep, alias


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
    # one reduction is enough unless it is not finite (NaN/inf, or an overflowing sum)
    if not torch.isfinite(vertices.sum()) and not torch.isfinite(vertices).all():
        raise InputError("vertices contain NaN or infinite values", "vertices")


def _take(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """values (K,)[index] for any index shape; index_select is several times faster on
    CPU than advanced indexing."""
    return values.index_select(0, index.reshape(-1)).view(index.shape)


def _propose(keep, alias, shape, generator, device) -> torch.Tensor:
    """Faces drawn from the alias table: one float64 uniform gives bucket and coin."""
    x = torch.rand(shape, generator=generator, dtype=torch.float64, device=device).mul_(keep.numel())
    bucket = x.long().clamp_(max=keep.numel() - 1)
    coin = x.sub_(bucket)
    return torch.where(coin < _take(keep, bucket), bucket, _take(alias, bucket))


def draw_faces(
    areas: torch.Tensor,
    n: int,
    generator: torch.Generator | None = None,
    method: str = "auto",
    candidates: int | None = None,
) -> torch.Tensor:
    """areas (B, F) -> (B, n) long face ids, each row iid with probability proportional
    to its areas. method: "alias" (shared proposal + rejection), "inverse_cdf", or
    "auto" (alias unless its acceptance rate is below MIN_ACCEPTANCE). `candidates` per
    row and round of the alias method (default: 4 standard deviations above the expected
    need, so about one row in 30,000 takes a second round; tests set it low)."""
    if method not in ("auto", "alias", "inverse_cdf"):
        raise ValueError(f"unknown method {method!r}")
    B, F = areas.shape
    device = areas.device
    proposal = areas.max(0).values  # (F,) >= every frame's area: acceptance ratios <= 1
    rate = (areas.sum(1, dtype=torch.float64) / proposal.sum(dtype=torch.float64)).min().item()
    if not rate > 0:
        raise InputError("mesh has zero surface area", "vertices")
    if method == "inverse_cdf" or (method == "auto" and rate < MIN_ACCEPTANCE):
        return draw_faces_inverse_cdf(areas, n, generator)
    keep, alias = alias_table(proposal)
    if candidates is None:
        candidates = math.ceil((n + 4 * math.sqrt(n) + 16) / rate)
    flat_areas = areas.T.contiguous().view(-1)  # face-major: free for face_areas' output
    frame = torch.arange(B, device=device)[:, None]

    def one_round(rows: int, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        face = _propose(keep, alias, (rows, candidates), generator, device)
        ratio = _take(flat_areas, face * B + frames).div_(_take(proposal, face))
        return face, torch.rand(rows, candidates, generator=generator, device=device, dtype=ratio.dtype) < ratio

    face, accepted = one_round(B, frame)
    rank = accepted.cumsum(1)
    if bool((rank[:, -1] >= n).all()):
        return torch.masked_select(face, accepted & (rank <= n)).view(B, n)  # row-major: each row's first n
    out = torch.empty(B, n, dtype=torch.long, device=device)
    for b in range(B):  # rare: top up the short rows round by round
        got = [face[b][accepted[b]]]
        while sum(len(g) for g in got) < n:
            f, a = one_round(1, frame[b : b + 1])
            got.append(f[0][a[0]])
        out[b] = torch.cat(got)[:n]
    return out


def draw_faces_inverse_cdf(areas: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """areas (B, F) -> (B, n) iid face ids by inverse-CDF search, row by row: for batches
    of unrelated meshes, where one shared proposal would reject most candidates."""
    B, F = areas.shape
    cdf = torch.cumsum(areas.double(), dim=1)
    # sorted uniforms from normalised exponential spacings (searchsorted on sorted queries
    # is ~2x faster); a per-row permutation restores an iid order
    spacings = torch.rand(B, n + 1, generator=generator, dtype=cdf.dtype, device=areas.device)
    spacings = torch.cumsum(spacings.neg_().log1p_().neg_(), dim=1)  # -log(1-u): finite for u in [0, 1)
    draws = spacings[:, :-1] * (cdf[:, -1:] / spacings[:, -1:])
    face_ids = torch.searchsorted(cdf, draws, right=True).clamp_(max=F - 1)
    order = torch.stack([torch.randperm(n, generator=generator, device=areas.device) for _ in range(B)])
    return torch.gather(face_ids, 1, order)


def _draw_barycentrics(count: int, generator, dtype, device) -> torch.Tensor:
    """(count, 3) weights uniform on the triangle: sqrt(u) is the distance from vertex 0."""
    u = torch.rand(2, count, generator=generator, dtype=dtype, device=device)
    weights = torch.empty(count, 3, dtype=dtype, device=device)
    r = u[0].sqrt_()
    torch.mul(r, u[1], out=weights[:, 2])
    torch.sub(r, weights[:, 2], out=weights[:, 1])
    weights[:, 0] = 1 - r
    return weights


def sample_surface_full(
    vertices: torch.Tensor, faces: torch.Tensor, n: int, generator: torch.Generator | None = None
) -> SurfaceSamples:
    """Draw n points per mesh, iid and uniform with respect to surface area.

    vertices (B, V, 3) share one topology faces (F, 3). Differentiable with respect to
    `vertices` (the face choice and barycentrics are constants).
    """
    faces = faces.to(device=vertices.device, dtype=torch.long)
    _check(vertices, faces, n)
    B, V = vertices.shape[:2]
    with torch.no_grad():
        areas = face_areas(vertices.detach(), faces)  # (B, F)
        if (areas.sum(1) <= 0).any():
            raise InputError("mesh has zero surface area", "vertices")
        face_ids = draw_faces(areas, n, generator)
        bary = _draw_barycentrics(B * n, generator, vertices.dtype, vertices.device)
    corner_ids = faces.index_select(0, face_ids.reshape(-1)).view(B, n * 3)
    corner_ids = corner_ids + (torch.arange(B, device=vertices.device) * V)[:, None]
    corners = vertices.reshape(B * V, 3).index_select(0, corner_ids.reshape(-1)).view(B * n, 3, 3)
    w = bary[:, :, None]
    points = torch.addcmul(torch.addcmul(corners[:, 0] * w[:, 0], corners[:, 1], w[:, 1]), corners[:, 2], w[:, 2])
    return SurfaceSamples(points=points.view(B, n, 3), face_ids=face_ids, barycentrics=bary.view(B, n, 3))


def sample_surface(
    vertices: torch.Tensor, faces: torch.Tensor, n: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Area-weighted points on each mesh: vertices (B, V, 3), faces (F, 3) -> (B, n, 3)."""
    return sample_surface_full(vertices, faces, n, generator).points
