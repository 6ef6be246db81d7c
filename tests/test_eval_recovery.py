"""Recovery evaluation and the reconstruction render on the toy dataset: the metrics of a
model equal the metrics computed by hand, the mean-pose baseline is finite and worse
than the ground truth, and the render writes its PNG and per-frame exports."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.data.dataset import Open4DDataset
from h4d.errors import InputError
from h4d.eval.metrics import mpjpe_mm, pve_mm
from h4d.eval.recovery import evaluate_mean_pose, evaluate_model, mean_training_pose

from conftest import toy_pose_offsets


@pytest.mark.parametrize("stage", [1, 2])
def test_evaluate_model_matches_hand_computed_metrics(toy_dataset, toy_body, toy_model, stage):
    root, _, _ = toy_dataset
    ds = Open4DDataset(root, "test", n_points=64, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    result = evaluate_model(toy_model, stage, ds, windows=3, batch_size=2)
    pve, mpjpe = [], []
    with torch.no_grad():
        for i in range(3):
            item = ds[i]
            out = toy_model.decode(toy_model.encode(item["points"][None]), stage=stage)
            pve.append(float(pve_mm(out.vertices_naked, item["vertices_naked"][None])))
            mpjpe.append(float(mpjpe_mm(out.keypoints, item["keypoints"][None])))
    assert result["windows"] == 3
    assert result["pve_mm"] == pytest.approx(np.mean(pve), rel=1e-4)
    assert result["mpjpe_mm"] == pytest.approx(np.mean(mpjpe), rel=1e-4)
    assert result["pa_mpjpe_mm"] <= result["mpjpe_mm"] + 1e-3  # alignment can only help


def test_mean_pose_baseline(toy_dataset, toy_body):
    root, _, _ = toy_dataset
    mean = mean_training_pose(root)
    assert mean.shape == (72,) and np.isfinite(mean).all()
    ds = Open4DDataset(root, "test", n_points=64, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    result = evaluate_mean_pose(toy_body, ds, mean, windows=4)
    assert result["accel_mm"] == pytest.approx(0.0, abs=1e-6)  # a constant pose does not move
    assert result["pve_mm"] > 1.0 and result["mpjpe_mm"] > 1.0


def test_reconstruction_window_and_filmstrip(toy_dataset, toy_body, toy_model, tmp_path):
    from h4d.eval.recovery import evaluate_model, reconstruct_window
    from h4d.viz.reconstruction import reconstruction_filmstrip

    root, _, _ = toy_dataset
    ds = Open4DDataset(root, "test", n_points=64, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    result = reconstruct_window(toy_model, 2, ds, 0)
    assert result["vertices_clothed"].shape == result["vertices_naked"].shape == (30, toy_body.num_vertices, 3)
    # the same number the evaluation gives for that window alone
    assert result["pve_mm"] == pytest.approx(evaluate_model(toy_model, 2, ds, windows=1)["pve_mm"], rel=1e-4)
    png = reconstruction_filmstrip(result["item"], result, toy_body.faces.numpy(), tmp_path / "r.png", "t", n_frames=3)
    assert png.stat().st_size > 1000
    with pytest.raises(InputError, match="out of range"):
        reconstruct_window(toy_model, 2, ds, len(ds))
