"""Validation on the dataset's fixed validation slice: PVE, MPJPE (mm) and the stage's loss."""

from __future__ import annotations

import torch
from torch.utils.data import DataLoader, Dataset, Subset

from h4d.data.dataset import collate
from h4d.eval.metrics import heading_error_deg, mpjpe_mm, offsets_l1_mm, pve_mm
from h4d.model.h4d import H4D


def validation_frames(num_frames: int, count: int, device: torch.device | str = "cpu") -> torch.Tensor | None:
    """Evenly spaced frames whose offsets are scored (None = all), the same at every validation."""
    if count <= 0 or count >= num_frames:
        return None
    return torch.linspace(0, num_frames - 1, count, device=device).round().long()


@torch.no_grad()
def validate(
    model: H4D, dataset: Dataset, stage: int, windows: int, batch_size: int,
    offset_frames: int, device: torch.device | str = "cpu",
) -> dict[str, float]:
    """Mean over the first `windows` validation windows (all when 0) of PVE and MPJPE of
    the stage's naked body, the frame-0 heading error (degrees), and in stage 2 the offset
    L1 on `offset_frames` frames."""
    count = len(dataset) if windows <= 0 else min(windows, len(dataset))
    loader = DataLoader(Subset(dataset, range(count)), batch_size=batch_size, shuffle=False, collate_fn=collate)
    frames = validation_frames(model.config.num_frames, offset_frames, device)
    was_training = model.training
    model.eval()
    sums = {"pve_mm": 0.0, "mpjpe_mm": 0.0, "heading_deg": 0.0, "offsets_mm": 0.0}
    try:
        for batch in loader:
            batch = batch.to(device)
            decoded = model.decode(model.encode(batch.points), stage, with_clothed=False, offset_frames=frames)
            sums["pve_mm"] += pve_mm(decoded.vertices_naked, batch.vertices_naked).sum().item()
            sums["mpjpe_mm"] += mpjpe_mm(decoded.keypoints, batch.keypoints).sum().item()
            sums["heading_deg"] += heading_error_deg(decoded.poses[:, 0, :3], batch.poses[:, 0, :3]).sum().item()
            if decoded.offsets is not None:
                target = batch.offsets if decoded.offset_frames is None else batch.offsets[:, decoded.offset_frames]
                sums["offsets_mm"] += offsets_l1_mm(decoded.offsets, target).sum().item()
    finally:
        model.train(was_training)
    result = {key: value / max(count, 1) for key, value in sums.items()}
    if stage == 1:
        del result["offsets_mm"]
    result["windows"] = float(count)
    return result
