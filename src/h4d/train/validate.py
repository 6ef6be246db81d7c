"""Validation on the dataset's fixed validation slice: the evaluation's own scoring
(h4d.eval.recovery.evaluate_model) of the stage's decode, with the offsets on fixed frames."""

from __future__ import annotations

import torch
from torch.utils.data import Dataset

from h4d.eval.recovery import evaluate_model, evenly_spaced_frames
from h4d.model.h4d import H4D


@torch.no_grad()
def validate(
    model: H4D,
    dataset: Dataset,
    stage: int,
    windows: int,
    batch_size: int,
    offset_frames: int,
    device: torch.device | str = "cpu",
) -> dict[str, float]:
    """PVE, MPJPE, PA-MPJPE, acceleration, heading error and (stage 2) offset L1 over the
    first `windows` validation windows (all when 0); the network's train/eval mode is kept."""
    frames = evenly_spaced_frames(model.config.num_frames, offset_frames, device)
    was_training = model.training
    model.eval()
    try:
        result = evaluate_model(model, stage, dataset, windows, batch_size, frames, device, progress=False)
    finally:
        model.train(was_training)
    result["windows"] = float(result["windows"])
    return result
