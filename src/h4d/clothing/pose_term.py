"""A deterministic pose-dependent clothing term, so clothing moves with the body.

Driven only by the rotations R_j (3x3, local, SMPL's meaning) of the 14 clothing joints
(h4d.body.joints.CLOTHING_JOINTS), so Shape-Comp's pose conditioning can learn it. With
c_v = |offset_v| (cloth thickness of vertex v) and m_v = min(c_v / 5 mm, 1) (0 on bare
skin), the canonical offsets of frame t are

    offsets_t[v] = offsets[v] + sum_k (1 - cos theta_k(t)) * m_v * wrinkle[v, k]        (1)
                              + sag[v] * sum_j W[v, j] (G_j(t)^T g - g)                 (2)

(1) Wrinkle bands at the 8 flexing joints k (hips, knees, shoulders, elbows):
    theta_k = rotation angle of R_k, so a band grows with flexion and vanishes at rest;
    wrinkle[v, k] = A_v * exp(-(s/sigma)^2) * sin(2 pi s / lambda) * n_v, with s the
    signed distance of v along the bone axis from joint k, n_v the offset direction,
    A_v = 0.6 * min(c_v, 2 cm), sigma = 6 cm, lambda = 3.5 cm, limited to the two body
    parts that meet at the joint (and to that side of the body).
(2) Sag of loose cloth under gravity g = (0, -1, 0): G_j(t) is joint j's rotation
    composed along the kinematic chain from the clothing joints only (other joints count
    as identity), W the body's skinning weights, so G^T g is gravity seen in the canonical
    pose of the limb; sag[v] = 0.5 * max(c_v - 6 mm, 0), so snug cloth (<= 6 mm) does not
    move and the displacement stays below the looseness (cloth never crosses the skin).
Both terms are 0 in the rest pose, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from h4d.body.joints import CLOTHING_JOINTS, NUM_JOINTS, SMPL_PARENTS
from h4d.body.rotations import axis_angle_to_matrix
from h4d.errors import InputError

# flexing joint -> (child joint giving the bone axis, mirror joint on the other side)
WRINKLE_JOINTS: dict[int, tuple[int, int]] = {
    1: (4, 2),
    2: (5, 1),  # hips: thigh axis
    4: (7, 5),
    5: (8, 4),  # knees: shin axis
    16: (18, 17),
    17: (19, 16),  # shoulders: upper-arm axis
    18: (20, 19),
    19: (21, 18),  # elbows: forearm axis
}
WRINKLE_SIGMA = 0.06
WRINKLE_WAVELENGTH = 0.035
WRINKLE_GAIN = 0.6
WRINKLE_MAX_AMPLITUDE = 0.02
SAG_GAIN = 0.5
SAG_SNUG = 0.006
COVER_FULL = 0.005
GRAVITY = (0.0, -1.0, 0.0)


@dataclass(frozen=True)
class PoseTermBasis:
    """Per-identity arrays of the pose term, kept only for the vertices they move."""

    num_vertices: int
    wrinkle_ids: np.ndarray  # (Nw,) int64 vertices inside some wrinkle band
    wrinkle: np.ndarray  # (Nw, 8, 3) float32 m_v * wrinkle[v, k] (order of WRINKLE_JOINTS)
    sag_ids: np.ndarray  # (Ns,) int64 vertices with loose cloth
    sag: np.ndarray  # (Ns,) float32
    sag_weights: np.ndarray  # (Ns, 24) float32 skinning weights of those vertices

    def tensors(self, dtype: torch.dtype, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
        key = (dtype, str(device))
        cache = self.__dict__.setdefault("_tensor_cache", {})
        if key not in cache:
            cache[key] = {
                "wrinkle_ids": torch.as_tensor(self.wrinkle_ids, device=device),
                # (8, Nw*3): one matmul with the (T, 8) flexion gives all bands
                "wrinkle": torch.as_tensor(self.wrinkle, dtype=dtype, device=device)
                .permute(1, 0, 2)
                .reshape(len(WRINKLE_JOINTS), -1)
                .contiguous(),
                "sag_ids": torch.as_tensor(self.sag_ids, device=device),
                "sag": torch.as_tensor(self.sag, dtype=dtype, device=device),
                "sag_weights": torch.as_tensor(self.sag_weights, dtype=dtype, device=device),
            }
        return cache[key]


def build_pose_basis(
    offsets: np.ndarray, v_shaped: np.ndarray, rest_joints: np.ndarray, segmentation: np.ndarray, weights: np.ndarray
) -> PoseTermBasis:
    """offsets (V,3) canonical clothing, v_shaped (V,3) naked canonical body, rest_joints
    (24,3), segmentation (V,) part index, weights (V,24) skinning weights."""
    offsets = np.asarray(offsets, np.float64)
    num_vertices = offsets.shape[0]
    for name, a, shape in (
        ("v_shaped", v_shaped, (num_vertices, 3)),
        ("rest_joints", rest_joints, (NUM_JOINTS, 3)),
        ("segmentation", segmentation, (num_vertices,)),
        ("weights", weights, (num_vertices, NUM_JOINTS)),
    ):
        if np.shape(a) != shape:
            raise InputError(f"{name} must be {shape}, got {np.shape(a)}")
    if not np.isfinite(offsets).all():
        raise InputError("offsets contain NaN or infinite values")
    thickness = np.linalg.norm(offsets, axis=1)
    direction = offsets / np.maximum(thickness, 1e-9)[:, None]
    cover = np.minimum(thickness / COVER_FULL, 1.0)
    amplitude = cover * WRINKLE_GAIN * np.minimum(thickness, WRINKLE_MAX_AMPLITUDE)
    wrinkle = np.zeros((num_vertices, len(WRINKLE_JOINTS), 3))
    for k, (joint, (child, mirror)) in enumerate(WRINKLE_JOINTS.items()):
        axis = rest_joints[child] - rest_joints[joint]
        axis /= np.linalg.norm(axis)
        s = (v_shaped - rest_joints[joint]) @ axis
        parent = SMPL_PARENTS[joint]
        in_parts = (segmentation == joint) | (segmentation == parent)
        # the parent part (pelvis, collar...) may span both sides: keep this side only
        this_side = np.linalg.norm(v_shaped - rest_joints[joint], axis=1) < np.linalg.norm(
            v_shaped - rest_joints[mirror], axis=1
        )
        band = np.exp(-((s / WRINKLE_SIGMA) ** 2)) * np.sin(2 * np.pi * s / WRINKLE_WAVELENGTH) * (in_parts & this_side)
        wrinkle[:, k] = (amplitude * band)[:, None] * direction
    sag = SAG_GAIN * np.maximum(thickness - SAG_SNUG, 0.0)
    wrinkle_ids = np.nonzero(np.abs(wrinkle).max(axis=(1, 2)) > 1e-6)[0]
    sag_ids = np.nonzero(sag > 0)[0]
    return PoseTermBasis(
        num_vertices=num_vertices,
        wrinkle_ids=wrinkle_ids,
        wrinkle=wrinkle[wrinkle_ids].astype(np.float32),
        sag_ids=sag_ids,
        sag=sag[sag_ids].astype(np.float32),
        sag_weights=np.asarray(weights, np.float32)[sag_ids],
    )


def clothing_chain_rotations(pose: torch.Tensor) -> torch.Tensor:
    """pose (T, 72) -> (T, 24, 3, 3): each joint's rotation composed along the chain of
    clothing joints only (the root and other joints are treated as identity)."""
    local = axis_angle_to_matrix(pose.reshape(-1, NUM_JOINTS, 3))
    eye = torch.eye(3, dtype=pose.dtype, device=pose.device).expand_as(local[:, 0])
    clothing = set(CLOTHING_JOINTS)
    chain: list[torch.Tensor] = []
    for j in range(NUM_JOINTS):  # parents precede children
        own = local[:, j] if j in clothing else eye
        chain.append(own if SMPL_PARENTS[j] < 0 else chain[SMPL_PARENTS[j]] @ own)
    return torch.stack(chain, dim=1)


def pose_offsets(offsets_cano: torch.Tensor, pose: torch.Tensor, basis: PoseTermBasis) -> torch.Tensor:
    """offsets_cano (V,3), pose (T,72) axis-angle -> per-frame canonical offsets (T,V,3)."""
    if offsets_cano.ndim != 2 or offsets_cano.shape[1] != 3:
        raise InputError(f"offsets_cano must be (V, 3), got {tuple(offsets_cano.shape)}")
    if pose.ndim != 2 or pose.shape[1] != 72:
        raise InputError(f"pose must be (T, 72), got {tuple(pose.shape)}")
    if pose.shape[0] == 0:
        raise InputError("pose has no frames")
    if not torch.isfinite(pose).all():
        raise InputError("pose contains NaN or infinite values")
    if basis.num_vertices != offsets_cano.shape[0]:
        raise InputError(f"pose basis is for {basis.num_vertices} vertices, offsets have {offsets_cano.shape[0]}")
    dtype, device = offsets_cano.dtype, offsets_cano.device
    b = basis.tensors(dtype, device)
    pose = pose.to(dtype)
    frames = pose.shape[0]
    local = axis_angle_to_matrix(pose.reshape(frames, NUM_JOINTS, 3))
    idx = torch.tensor(list(WRINKLE_JOINTS), device=device)
    flex = (3.0 - local[:, idx].diagonal(dim1=-2, dim2=-1).sum(-1)) / 2.0  # (T, 8) = 1 - cos(theta)
    out = offsets_cano.unsqueeze(0).repeat(frames, 1, 1)
    out.index_add_(1, b["wrinkle_ids"], (flex @ b["wrinkle"]).reshape(frames, -1, 3))
    gravity = torch.tensor(GRAVITY, dtype=dtype, device=device)
    chain = clothing_chain_rotations(pose)  # (T, 24, 3, 3)
    # G^T g - g per joint, blended after the subtraction so the rest pose gives exactly 0
    # even though float weights do not sum to exactly 1
    gravity_change = torch.einsum("tjab,a->tjb", chain, gravity) - gravity  # (T, 24, 3)
    sag_dir = torch.matmul(b["sag_weights"], gravity_change)  # (T, Ns, 3)
    out.index_add_(1, b["sag_ids"], b["sag"][None, :, None] * sag_dir)
    return out


# The name a dataset manifest records for the pose term its offsets were built with: the
# dotted path of `pose_offsets` itself (tests/test_clothing_pose_term.py resolves it).
POSE_TERM_NAME = f"{__name__}.{pose_offsets.__name__}"
