"""Shape & motion recovery (feed-forward): a trained checkpoint on a dataset split, and the
mean-pose baseline, scored with PVE, MPJPE, PA-MPJPE and acceleration (mm)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from h4d.eval.motion_metrics import acceleration_error_mm, acceleration_mm, pa_mpjpe_mm
from h4d.train.metrics import mpjpe_mm, pve_mm

METRICS = ("pve_mm", "mpjpe_mm", "pa_mpjpe_mm", "accel_error_mm", "accel_mm")


def load_trained_model(checkpoint: str | Path, device: str = "cpu"):
    """(H4D in eval mode, its stage, the checkpoint payload) from a training checkpoint."""
    from h4d.body.model import BodyModel
    from h4d.config import from_dict
    from h4d.model.h4d import H4D
    from h4d.train import checkpoint as ckpt
    from h4d.train.config import RunConfig

    payload = ckpt.load_checkpoint(checkpoint)
    cfg = from_dict(RunConfig, payload["config"], source=checkpoint)
    body = BodyModel.load(cfg.body)
    ckpt.check_body(payload, body)
    model = H4D(cfg.model, body, ckpt.lmm_from_state(payload["lmm"], payload["path"]),
                hierarchy_cache=Path.home() / ".cache" / "h4d")
    ckpt.restore_model(payload, model)
    return model.to(device).eval(), int(payload["stage"]), payload


def _scores(naked: torch.Tensor, keypoints: torch.Tensor, batch: dict) -> dict[str, torch.Tensor]:
    return {
        "pve_mm": pve_mm(naked, batch["vertices_naked"]),
        "mpjpe_mm": mpjpe_mm(keypoints, batch["keypoints"]),
        "pa_mpjpe_mm": pa_mpjpe_mm(keypoints, batch["keypoints"]),
        "accel_error_mm": acceleration_error_mm(keypoints, batch["keypoints"]),
        "accel_mm": acceleration_mm(keypoints),
    }


def _mean(rows: list[dict[str, torch.Tensor]], count: int) -> dict[str, float]:
    out = {k: float(torch.cat([r[k] for r in rows]).mean()) for k in METRICS}
    out["windows"] = count
    return out


def _loader(dataset, windows: int, batch_size: int):
    from h4d.train.batches import collate

    count = len(dataset) if windows <= 0 else min(windows, len(dataset))
    return DataLoader(Subset(dataset, range(count)), batch_size=batch_size, shuffle=False, collate_fn=collate), count


@torch.no_grad()
def evaluate_model(model, stage: int, dataset, windows: int = 0, batch_size: int = 4) -> dict[str, float]:
    """Feed-forward recovery: encode the window's points, decode the naked body."""
    loader, count = _loader(dataset, windows, batch_size)
    rows = []
    for batch in tqdm(loader, desc=f"evaluate stage {stage}", unit="batch"):
        decoded = model.decode(model.encode(batch["points"]), stage=stage)
        rows.append(_scores(decoded.vertices_naked, decoded.keypoints, batch))
    return _mean(rows, count)


def mean_training_pose(root: str | Path) -> np.ndarray:
    """(72,) mean over every frame of every training window (canonical windows)."""
    from h4d.train.lmm_fit import training_pose_windows

    poses, _, _ = training_pose_windows(root)
    return poses.reshape(-1, 72).mean(0)


@torch.no_grad()
def evaluate_mean_pose(body, dataset, mean_pose: np.ndarray, windows: int = 0, batch_size: int = 4) -> dict[str, float]:
    """The trivial baseline: every frame the mean training pose, mean shape (β = 0)."""
    loader, count = _loader(dataset, windows, batch_size)
    pose = torch.as_tensor(mean_pose, dtype=torch.float32)[None]
    out = body(torch.zeros(1, body.num_betas), pose)
    rows = []
    for batch in loader:
        b, t = batch["keypoints"].shape[:2]
        naked = out.vertices[None].expand(b, t, -1, -1)
        keypoints = out.keypoints[None].expand(b, t, -1, -1)
        rows.append(_scores(naked, keypoints, batch))
    return _mean(rows, count)
