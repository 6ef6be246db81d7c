"""Fit the Linear Motion Model on every training window of a built dataset folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.motion.rotations import canonical_window

from h4d.data import store
from h4d.data.windows import WINDOW
from h4d.errors import InputError
from h4d.model.lmm import LinearMotionModel


def training_pose_windows(root: str | Path) -> tuple[np.ndarray, float, str]:
    """(W, 30, 72) float32 poses of the dataset's training windows (validation slice
    excluded), its fps and its body fingerprint."""
    root = Path(root)
    manifest = store.load_manifest(root)
    clips = store.load_clips(root)
    windows = store.load_windows(root)
    if "train" not in windows:
        raise InputError("windows of split 'train' are missing", root / "windows.npz")
    train = np.asarray(windows["train"], dtype=np.int64)
    if train.ndim != 2 or train.shape[1] != 2 or len(train) == 0:
        raise InputError(f"training windows have shape {train.shape}, expected (W>0, 2)", root / "windows.npz")
    lengths = np.diff(clips.frame_offsets)
    if train[:, 0].min() < 0 or train[:, 0].max() >= len(lengths) or (train[:, 1] < 0).any() \
            or (train[:, 1] + WINDOW > lengths[train[:, 0]]).any():
        raise InputError("training windows fall outside their clips", root / "windows.npz")
    first = clips.frame_offsets[train[:, 0]] + train[:, 1]  # (W,) first frame in the packed poses
    poses = clips.poses[first[:, None] + np.arange(WINDOW)[None]]  # (W, 30, 72)
    poses = canonical_window(poses)  # as Clips.window gives them to the dataset
    try:
        fingerprint = str(manifest["body"]["fingerprint"])
    except (KeyError, TypeError):
        raise InputError("manifest has no body fingerprint", root / "manifest.json") from None
    return poses.astype(np.float32, copy=False), float(clips.fps), fingerprint


def fit_lmm_from_dataset(root: str | Path, variance_rot: float = 0.9, variance_body: float = 0.9) -> LinearMotionModel:
    poses, fps, fingerprint = training_pose_windows(root)
    return LinearMotionModel.fit(poses, fps, fingerprint, variance_rot, variance_body)
