"""Evaluation metrics in millimetres and degrees (REFERENCE.md "Evaluation conventions").

Body metrics take (B, T, K, 3) tensors and return (B,), frames averaged per window: PVE,
MPJPE (pelvis-aligned), PA-MPJPE (per-frame similarity Procrustes), acceleration and its
error, the canonical-offset L1, and the frame-0 heading error. Surface metrics take one
pair of meshes (numpy): volumetric IoU and Chamfer-L1 / -L2 from 100k points each
(`surface_scores`). One module for training's validation and for evaluation.
"""

from __future__ import annotations

import numpy as np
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


def heading_error_deg(predicted_root: torch.Tensor, target_root: torch.Tensor) -> torch.Tensor:
    """Angle between the predicted and true facing directions about the vertical axis.

    predicted_root / target_root (..., 3) root axis-angle; the body faces +Z and Y is up,
    so the heading is the angle of R e_z in the XZ plane. Returns (...) degrees in [0, 180]."""
    from h4d.body.rotations import axis_angle_to_matrix

    if predicted_root.shape != target_root.shape or predicted_root.shape[-1] != 3:
        raise InputError(
            f"heading error: root rotations {tuple(predicted_root.shape)} and {tuple(target_root.shape)} "
            "must be equal (..., 3)"
        )
    forward_pred = axis_angle_to_matrix(predicted_root)[..., :, 2]
    forward_true = axis_angle_to_matrix(target_root)[..., :, 2]
    angle_pred = torch.atan2(forward_pred[..., 0], forward_pred[..., 2])
    angle_true = torch.atan2(forward_true[..., 0], forward_true[..., 2])
    difference = torch.remainder(angle_pred - angle_true + torch.pi, 2 * torch.pi) - torch.pi
    return difference.abs() * (180.0 / torch.pi)


def offsets_l1_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean per-vertex L1 norm of canonical-offset errors: (B, F, V, 3) pair -> (B,) mm."""
    _check(predicted, target, "offset error")
    return (predicted - target).abs().sum(dim=-1).mean(dim=(1, 2)) * 1000.0


def _check(predicted: torch.Tensor, target: torch.Tensor, name: str) -> None:
    if predicted.shape != target.shape or predicted.ndim != 4 or predicted.shape[-1] != 3:
        raise InputError(
            f"{name}: prediction {tuple(predicted.shape)} and target {tuple(target.shape)} must be equal (B, T, K, 3)"
        )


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


def acceleration_error_per_frame_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B, T, K, 3) pair -> (B, T-2) error of the second finite differences at frames 1..T-2,
    keypoints averaged (where in a window the motion goes wrong, e.g. at a seam)."""
    _check(predicted, target, "acceleration error")
    diff = predicted - target
    return (diff[:, 2:] - 2 * diff[:, 1:-1] + diff[:, :-2]).norm(dim=-1).mean(-1) * 1000.0


def acceleration_error_mm(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B, T, K, 3) pair -> (B,) mean error of the second finite differences."""
    return acceleration_error_per_frame_mm(predicted, target).mean(-1)


# ---------------------------------------------------------------------------- surfaces
SURFACE_POINTS = 100_000  # per surface, REFERENCE.md (Occupancy Networks / Flow)
BOX_PADDING = 0.1  # IoU points fill the union of both bounding boxes, widened by 10 % per side


def volumetric_iou(
    predicted_vertices: np.ndarray,
    predicted_faces: np.ndarray,
    target_vertices: np.ndarray,
    target_faces: np.ndarray,
    n_points: int = SURFACE_POINTS,
    seed: int = 0,
) -> float:
    """IoU of two closed meshes' volumes from `n_points` uniform points in the padded union of
    their bounding boxes (inside = generalised winding number > 0.5, robust where a posed
    body overlaps itself). Returns a fraction in [0, 1]."""
    from h4d.geometry.inside import inside_mesh

    low = np.minimum(predicted_vertices.min(0), target_vertices.min(0))
    high = np.maximum(predicted_vertices.max(0), target_vertices.max(0))
    pad = BOX_PADDING * (high - low)
    rng = np.random.default_rng(seed)
    queries = rng.uniform(low - pad, high + pad, size=(n_points, 3))
    inside_pred = inside_mesh(predicted_vertices, predicted_faces, queries)
    inside_true = inside_mesh(target_vertices, target_faces, queries)
    union = np.logical_or(inside_pred, inside_true).sum()
    if union == 0:
        raise InputError("IoU: neither mesh encloses any of the sampled points (are the meshes closed?)")
    return float(np.logical_and(inside_pred, inside_true).sum() / union)


def surface_points(
    vertices: np.ndarray, faces: np.ndarray, n_points: int = SURFACE_POINTS, seed: int = 0
) -> np.ndarray:
    """(n_points, 3) area-weighted samples of one mesh, seeded."""
    from h4d.geometry.sampling import sample_surface

    generator = torch.Generator().manual_seed(seed)
    v = torch.as_tensor(np.asarray(vertices, dtype=np.float64))[None]
    return sample_surface(v, torch.as_tensor(np.asarray(faces)).long(), n_points, generator)[0].numpy()


def surface_scores(
    predicted_vertices: np.ndarray,
    predicted_faces: np.ndarray,
    target_vertices: np.ndarray,
    target_faces: np.ndarray,
    n_points: int = SURFACE_POINTS,
    seed: int = 0,
    with_iou: bool = True,
) -> dict[str, float]:
    """One predicted mesh against the true one (metres in): iou, chamfer_l1_mm (mean of
    accuracy and completeness), chamfer_l2_cm2 (mean of the squared ones, in cm²),
    accuracy_mm (prediction -> truth) and completeness_mm (truth -> prediction)."""
    from h4d.geometry.chamfer import chamfer_scores

    scores = chamfer_scores(
        surface_points(predicted_vertices, predicted_faces, n_points, seed),
        surface_points(target_vertices, target_faces, n_points, seed + 1),
    )
    out = {
        "chamfer_l1_mm": scores["chamfer_l1"] * 1000.0,
        "chamfer_l2_cm2": scores["chamfer_l2"] * 1e4,
        "accuracy_mm": scores["accuracy"] * 1000.0,
        "completeness_mm": scores["completeness"] * 1000.0,
    }
    if with_iou:
        out["iou"] = volumetric_iou(
            predicted_vertices, predicted_faces, target_vertices, target_faces, n_points, seed + 2
        )
    return out
