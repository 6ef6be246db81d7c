"""The baselines of PROTOCOL.md that need no training.

- `fit_per_frame`: the body's shape and pose fitted to each frame's points on its own
  (Chamfer + the same priors, no temporal model, no clothing).
- `interpolate_poses`: temporal completion by spherical interpolation of the per-frame fit
  between the nearest observed frames (held constant beyond the first / last).
- `extrapolate_poses`: future prediction by constant velocity: the last observed frame's
  rotation change per frame, repeated.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from h4d.body.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    quaternion_to_axis_angle,
)
from h4d.errors import InputError
from h4d.fit.observations import Observations
from h4d.fit.prior import GaussianPosePrior
from h4d.geometry.chamfer import chamfer_loss
from h4d.geometry.knn import KDTrees
from h4d.geometry.sampling import sample_surface


@dataclass
class PerFrameFit:
    betas: np.ndarray  # (T, 10) per frame (NaN for unobserved frames)
    poses: np.ndarray  # (T, 72) per frame (NaN for unobserved frames)
    seconds: float


def fit_per_frame(
    body,
    observations: Observations,
    iterations: int = 200,
    points: int = 1024,
    headings: int = 4,
    choose_after: int = 40,
    lr: float = 3e-2,
    prior: GaussianPosePrior | None = None,
    seed: int = 0,
    progress: bool = False,
) -> PerFrameFit:
    """Fit (β_t, θ_t) of the naked body to every observed frame independently.

    A zero pose faces +Z; a frame facing away would stay in that local minimum, so each frame
    starts from `headings` turns about the vertical axis and keeps the best after
    `choose_after` iterations (a standard multi-start; the learned model needs none)."""
    if headings > 1 and iterations < choose_after:
        raise InputError(f"per-frame fit: {iterations} iterations, fewer than choose_after={choose_after}")
    prior = prior or GaussianPosePrior.packaged()
    start = time.perf_counter()
    obs = observations.subsampled(points, seed)
    frames = obs.observed_frames
    trees = KDTrees([obs.frames[t] for t in frames])
    g = torch.Generator().manual_seed(seed)
    n_frames = len(frames)
    yaw = torch.arange(headings, dtype=torch.float32) * (2 * math.pi / headings)
    poses = torch.zeros(headings, n_frames, 72)
    poses[:, :, 1] = yaw[:, None]
    poses = poses.reshape(-1, 72).requires_grad_(True)
    betas = torch.zeros(headings * n_frames, body.num_betas, requires_grad=True)
    tree_ids = list(range(n_frames)) * headings
    optimizer = torch.optim.Adam([poses, betas], lr=lr)
    for it in tqdm(range(iterations), desc="per-frame fit", disable=not progress, leave=False):
        optimizer.zero_grad(set_to_none=True)
        out = body(betas, poses)
        samples = sample_surface(out.vertices, body.faces, points, g)
        data = chamfer_loss(samples, trees, tree_ids, predicted_to_observed=not obs.partial)
        scale = 1.0 + it
        loss = scale * data.sum() + (betas.square().mean(-1).sum() + 0.1 * prior.penalty(poses).sum()) / scale
        loss.backward()
        optimizer.step()
        if it + 1 == choose_after and headings > 1:
            best = data.detach().reshape(headings, n_frames).argmin(0)  # (F,)
            keep = best * n_frames + torch.arange(n_frames)
            poses = poses.detach()[keep].requires_grad_(True)
            betas = betas.detach()[keep].requires_grad_(True)
            tree_ids = list(range(n_frames))
            optimizer = torch.optim.Adam([poses, betas], lr=lr)
    all_betas = np.full((obs.num_frames, body.num_betas), np.nan, np.float32)
    all_poses = np.full((obs.num_frames, 72), np.nan, np.float32)
    all_betas[frames], all_poses[frames] = betas.detach().numpy(), poses.detach().numpy()
    return PerFrameFit(all_betas, all_poses, time.perf_counter() - start)


def _quaternions(poses: np.ndarray) -> np.ndarray:
    t = torch.as_tensor(poses, dtype=torch.float64).reshape(*poses.shape[:-1], -1, 3)
    return matrix_to_quaternion(axis_angle_to_matrix(t)).numpy()


def interpolate_poses(poses: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """(T, 72) poses valid on `observed` frames -> (T, 72) with every other frame slerped
    between its nearest observed neighbours, per joint (held beyond the ends)."""
    from h4d.body.rotations import slerp

    observed_idx = np.flatnonzero(observed)
    if len(observed_idx) == 0:
        raise InputError("interpolation needs at least one observed frame")
    quats = _quaternions(poses[observed_idx])  # (O, 24, 4)
    out = np.array(poses, dtype=np.float64, copy=True)
    for t in range(len(poses)):
        if observed[t]:
            continue
        after = np.searchsorted(observed_idx, t)
        if after == 0 or after == len(observed_idx):
            q = quats[0 if after == 0 else -1]
        else:
            t0, t1 = observed_idx[after - 1], observed_idx[after]
            q = slerp(quats[after - 1], quats[after], np.full(quats.shape[1], (t - t0) / (t1 - t0)))
        out[t] = quaternion_to_axis_angle(torch.as_tensor(q)).numpy().reshape(-1)
    return out.astype(np.float32)


def extrapolate_poses(poses: np.ndarray, last_observed: int, num_frames: int) -> np.ndarray:
    """Constant velocity: frames after `last_observed` continue the rotation change per frame
    of each joint between frames last_observed - 1 and last_observed. -> (num_frames, 72)."""
    if last_observed < 1:
        raise InputError("constant-velocity extrapolation needs two observed frames")
    rot = axis_angle_to_matrix(
        torch.as_tensor(poses[: last_observed + 1], dtype=torch.float64).reshape(last_observed + 1, -1, 3)
    )
    step = rot[-1] @ rot[-2].transpose(-1, -2)  # (J, 3, 3) left-multiplied change per frame
    out = np.zeros((num_frames, poses.shape[-1]), np.float64)
    out[: last_observed + 1] = poses[: last_observed + 1]
    current = rot[-1]
    for t in range(last_observed + 1, num_frames):
        current = step @ current
        out[t] = matrix_to_axis_angle(current).numpy().reshape(-1)
    return out.astype(np.float32)
