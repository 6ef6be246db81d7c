"""Shape & motion recovery (feed-forward): a trained checkpoint on a dataset split, and the
mean-pose baseline, scored with PVE, MPJPE, PA-MPJPE and acceleration (mm)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from h4d.eval.metrics import (
    acceleration_error_mm,
    acceleration_mm,
    heading_error_deg,
    mpjpe_mm,
    offsets_l1_mm,
    pa_mpjpe_mm,
    pve_mm,
)

METRICS = ("pve_mm", "mpjpe_mm", "pa_mpjpe_mm", "accel_error_mm", "accel_mm", "heading_deg")


def _scores(naked: torch.Tensor, keypoints: torch.Tensor, batch: dict, root0: torch.Tensor) -> dict[str, torch.Tensor]:
    """root0 (B, 3): the predicted frame-0 root orientation (axis-angle), for the heading error."""
    return {
        "heading_deg": heading_error_deg(root0, batch.poses[:, 0, :3]),
        "pve_mm": pve_mm(naked, batch.vertices_naked),
        "mpjpe_mm": mpjpe_mm(keypoints, batch.keypoints),
        "pa_mpjpe_mm": pa_mpjpe_mm(keypoints, batch.keypoints),
        "accel_error_mm": acceleration_error_mm(keypoints, batch.keypoints),
        "accel_mm": acceleration_mm(keypoints),
    }


def _mean(rows: list[dict[str, torch.Tensor]], count: int) -> dict[str, float]:
    out = {k: float(torch.cat([r[k] for r in rows]).mean()) for k in METRICS}
    if rows and "offsets_mm" in rows[0]:
        out["offsets_mm"] = float(torch.cat([r["offsets_mm"] for r in rows]).mean())
    out["heading_deg_median"] = float(torch.cat([r["heading_deg"] for r in rows]).median())
    out["windows"] = count
    return out


def _loader(dataset, windows: int, batch_size: int):
    from h4d.data.dataset import collate

    count = len(dataset) if windows <= 0 else min(windows, len(dataset))
    return DataLoader(Subset(dataset, range(count)), batch_size=batch_size, shuffle=False, collate_fn=collate), count


def evenly_spaced_frames(num_frames: int, count: int, device: torch.device | str = "cpu") -> torch.Tensor | None:
    """`count` evenly spaced frame indices (None = all frames): where the clothing offsets are
    scored, the same at every validation and evaluation (the graph decoder is the cost)."""
    if count <= 0 or count >= num_frames:
        return None
    return torch.linspace(0, num_frames - 1, count, device=device).round().long()


@torch.no_grad()
def evaluate_model(
    model,
    stage: int,
    dataset,
    windows: int = 0,
    batch_size: int = 4,
    offset_frames: torch.Tensor | None = None,
    device: torch.device | str = "cpu",
    progress: bool = True,
) -> dict[str, float]:
    """Feed-forward recovery: encode each window's points, decode the naked body, score it
    (METRICS, the median heading error) and, when Shape-Comp decodes, the canonical-offset L1
    (on `offset_frames`, all frames when None). Training's validation is this function."""
    loader, count = _loader(dataset, windows, batch_size)
    rows = []
    for batch in tqdm(loader, desc=f"evaluate stage {stage}", unit="batch", disable=not progress, leave=False):
        batch = batch.to(device)
        decoded = model.decode(model.encode(batch.points), stage=stage, with_clothed=False, offset_frames=offset_frames)
        row = _scores(decoded.vertices_naked, decoded.keypoints, batch, decoded.poses[:, 0, :3])
        if decoded.offsets is not None:
            target = batch.offsets if decoded.offset_frames is None else batch.offsets[:, decoded.offset_frames]
            row["offsets_mm"] = offsets_l1_mm(decoded.offsets, target)
        rows.append({k: v.cpu() for k, v in row.items()})
    return _mean(rows, count)


@torch.no_grad()
def reconstruct_window(model, stage: int, dataset, index: int) -> dict:
    """Encode and decode window `index` of `dataset`: the window's item, the predicted
    (T, V, 3) clothed / naked vertices and offsets as numpy arrays, and its PVE / MPJPE (mm)."""
    from h4d.data.dataset import window_item

    item = window_item(dataset, index)
    decoded = model.decode(model.encode(item["points"][None]), stage=stage)
    naked = decoded.vertices_naked
    clothed = decoded.vertices_clothed if decoded.vertices_clothed is not None else naked
    return {
        "item": item,
        "vertices_clothed": clothed[0].numpy(),
        "vertices_naked": naked[0].numpy(),
        "offsets": None if decoded.offsets is None else decoded.offsets[0].numpy(),
        "pve_mm": float(pve_mm(naked, item["vertices_naked"][None])),
        "mpjpe_mm": float(mpjpe_mm(decoded.keypoints, item["keypoints"][None])),
    }


def mean_training_pose(root: str | Path) -> np.ndarray:
    """(72,) mean over every frame of every training window (canonical windows)."""
    from h4d.data.store import training_pose_windows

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
        b, t = batch.keypoints.shape[:2]
        naked = out.vertices[None].expand(b, t, -1, -1)
        keypoints = out.keypoints[None].expand(b, t, -1, -1)
        rows.append(_scores(naked, keypoints, batch, pose[:, :3].expand(b, -1)))
    return _mean(rows, count)
