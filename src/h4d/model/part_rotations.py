"""Joint rotations from per-point body-part and canonical-position estimates.

Each input point carries a body-part assignment and the position on the canonical
(template, T-pose) body it belongs to. A rigid part j then maps its canonical points onto
its posed points by one rotation G_j (plus a translation), which a weighted Kabsch /
Procrustes fit recovers in closed form; SMPL's local rotations are R_j = G_parent(j)^T G_j
and the root's is G_0. This is the geometric read-out of PTF-style per-point
supervision: the network learns thousands of per-point targets per frame instead of
regressing 24 rotations from one pooled descriptor.

The fit is not differentiated (an SVD's gradient explodes for near-cylindrical parts, whose
two smaller singular values are close): the per-point heads learn from their own losses.
"""

from __future__ import annotations

import torch


@torch.no_grad()
def part_rotations(
    points: torch.Tensor,  # (M, N, 3) posed points of M frames
    canonical: torch.Tensor,  # (M, N, 3) their canonical-body positions
    part_weights: torch.Tensor,  # (M, N, J) part assignment (one-hot, or any non-negative weights)
    parents: tuple[int, ...] | list[int],  # (J,) kinematic tree, parents[0] = -1, parents[j] < j
    min_mass: float = 8.0,
) -> torch.Tensor:
    """-> local joint rotations (M, J, 3, 3), SMPL's convention (global G_j = G_parent R_j).

    A part whose total weight in a frame is below `min_mass` points (too few to fix a
    rotation: e.g. SMPL's collar bones hold 13-15 of 6890 vertices) keeps its parent's
    global rotation, i.e. a local identity; the root then is the identity.

    Soft weights are allowed but fragile: a point far from a part with even 1 % of its
    weight there moves that part's covariance as much as its own points do."""
    m, _, j = part_weights.shape
    if points.shape != canonical.shape or points.shape[:2] != part_weights.shape[:2] or len(parents) != j:
        raise ValueError(
            f"points {tuple(points.shape)}, canonical {tuple(canonical.shape)}, "
            f"part_weights {tuple(part_weights.shape)} and {len(parents)} parents do not fit"
        )
    weights = part_weights.float()
    points, canonical = points.float(), canonical.float()
    mass = weights.sum(1)  # (M, J)
    # per part: weighted means of u, x and of the outer products u x^T, as batched matmuls
    # (M, J, N) @ (M, N, 3 + 3 + 9); float32 is ample for body-sized coordinates
    outer = (canonical[..., :, None] * points[..., None, :]).reshape(m, -1, 9)
    moments = weights.transpose(1, 2) @ torch.cat([canonical, points, outer], dim=-1)
    moments = (moments / mass.clamp_min(1e-9)[..., None]).double()
    centre_u, centre_x = moments[..., :3], moments[..., 3:6]
    # weighted cross-covariance sum_i w_i (u_i - u_bar)(x_i - x_bar)^T, per frame and part
    cross = moments[..., 6:].reshape(m, j, 3, 3) - centre_u[..., :, None] * centre_x[..., None, :]
    u, _, vh = torch.linalg.svd(cross)
    v = vh.transpose(-1, -2)
    fix = torch.ones(m, j, 3, dtype=cross.dtype, device=cross.device)
    fix[..., 2] = torch.sign(torch.linalg.det(v @ u.transpose(-1, -2)))
    fitted = v @ torch.diag_embed(fix) @ u.transpose(-1, -2)  # (M, J, 3, 3): u -> x
    eye = torch.eye(3, dtype=cross.dtype, device=cross.device).expand(m, 3, 3)
    enough = (mass >= min_mass)[..., None, None]  # (M, J, 1, 1)
    global_rot: list[torch.Tensor] = []
    for joint, parent in enumerate(parents):
        inherited = eye if parent < 0 else global_rot[parent]
        global_rot.append(torch.where(enough[:, joint], fitted[:, joint], inherited))
    glob = torch.stack(global_rot, dim=1)
    parent_rot = torch.stack([eye if p < 0 else glob[:, p] for p in parents], dim=1)
    return (parent_rot.transpose(-1, -2) @ glob).to(part_weights.dtype)
