"""Fit the Linear Motion Model on every training window of a built dataset folder."""

from __future__ import annotations

from pathlib import Path

from h4d.data.store import training_pose_windows
from h4d.model.lmm import LinearMotionModel


def fit_lmm_from_dataset(
    root: str | Path,
    variance_rot: float = 0.9,
    variance_body: float = 0.9,
    whiten: bool = False,
    root_relative: bool = False,
) -> LinearMotionModel:
    poses, fps, fingerprint = training_pose_windows(root)
    return LinearMotionModel.fit(poses, fps, fingerprint, variance_rot, variance_body, whiten, root_relative)
