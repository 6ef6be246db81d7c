"""A Gaussian pose prior on the 69 body-joint angles, fitted on training poses.

IPNet's prior (used by the paper) is licensed; this one is the same model, a Gaussian with
mean and covariance of the axis-angle body joints, learned from our own training motion.
`penalty` is the Mahalanobis distance squared, divided by the dimension (1 on average for
poses drawn from the prior).

    prior = GaussianPosePrior.fit(poses)        # poses (N, 72) or (N, 69)
    prior.save("prior.npz"); prior = GaussianPosePrior.load("prior.npz")
    loss = prior.penalty(poses)                 # (..., 72) tensor -> (...)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from h4d.errors import InputError
from h4d.io import load_npz, save_npz_atomic

BODY_DIMS = 69  # the 23 body joints; the root orientation (first 3 of 72) is free
REGULARISATION = 1e-4  # rad², added to the covariance diagonal so the precision is finite


class GaussianPosePrior:
    def __init__(self, mean: np.ndarray, precision: np.ndarray, count: int):
        mean, precision = np.asarray(mean, np.float64), np.asarray(precision, np.float64)
        if mean.shape != (BODY_DIMS,) or precision.shape != (BODY_DIMS, BODY_DIMS):
            raise InputError(
                f"pose prior must have mean ({BODY_DIMS},) and precision ({BODY_DIMS}, {BODY_DIMS}), "
                f"got {mean.shape} and {precision.shape}"
            )
        if not (np.isfinite(mean).all() and np.isfinite(precision).all()):
            raise InputError("pose prior contains NaN or infinite values")
        self.mean, self.precision, self.count = mean, precision, int(count)
        # L with L L^T = precision: the penalty is |(x - mean) L|^2, one matmul
        self._factor = np.linalg.cholesky(0.5 * (precision + precision.T))

    @classmethod
    def fit(cls, poses: np.ndarray) -> "GaussianPosePrior":
        poses = np.asarray(poses, np.float64).reshape(-1, np.asarray(poses).shape[-1])
        if poses.shape[-1] == 72:
            poses = poses[:, 3:]
        if poses.shape[-1] != BODY_DIMS or len(poses) < 2 * BODY_DIMS:
            raise InputError(f"a pose prior needs >= {2 * BODY_DIMS} poses of 72 or 69 values, got {poses.shape}")
        if not np.isfinite(poses).all():
            raise InputError("training poses contain NaN or infinite values")
        covariance = np.cov(poses, rowvar=False) + REGULARISATION * np.eye(BODY_DIMS)
        return cls(poses.mean(0), np.linalg.inv(covariance), len(poses))

    def penalty(self, poses: torch.Tensor) -> torch.Tensor:
        """poses (..., 72) or (..., 69) -> (...) squared Mahalanobis distance / 69."""
        body = poses[..., 3:] if poses.shape[-1] == 72 else poses
        if body.shape[-1] != BODY_DIMS:
            raise InputError(f"pose prior takes (..., 72) or (..., 69) poses, got {tuple(poses.shape)}")
        mean = torch.as_tensor(self.mean, dtype=poses.dtype, device=poses.device)
        factor = torch.as_tensor(self._factor, dtype=poses.dtype, device=poses.device)
        return ((body - mean) @ factor).square().sum(-1) / BODY_DIMS

    def save(self, path: str | Path) -> None:
        save_npz_atomic(path, mean=self.mean, precision=self.precision, count=np.int64(self.count))

    @classmethod
    def load(cls, path: str | Path) -> "GaussianPosePrior":
        arrays = load_npz(path, "pose prior", ("mean", "precision", "count"))
        return cls(arrays["mean"], arrays["precision"], int(arrays["count"]))

    @classmethod
    def packaged(cls) -> "GaussianPosePrior":
        """The prior fitted on CMU-Open4D's training windows (every frame), shipped with h4d."""
        from h4d.paths import packaged

        return cls.load(packaged("fit", "assets", "pose_prior_open4d.npz"))
