"""The training objective matches H4D.decode and the model's losses; frame-subset offsets;
stage-1 parameter selection; validation metrics in millimetres; LMM fitting from a dataset."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.errors import InputError
from h4d.model.config import H4DConfig
from h4d.model.h4d import H4D, Codes
from h4d.model.lmm import LinearMotionModel
from h4d.model.losses import Targets, h4d_loss
from h4d.data.store import training_pose_windows
from h4d.train.lmm_fit import fit_lmm_from_dataset
from h4d.eval.metrics import mpjpe_mm, offsets_l1_mm, pve_mm
from h4d.train.objective import TrainingObjective, stage_parameters
from h4d.eval.recovery import evenly_spaced_frames
from test_lmm import motion_windows
from test_model_synthetic_body import synthetic_body


@pytest.fixture(scope="module")
def model():
    body = synthetic_body(2)
    lmm = LinearMotionModel.fit(motion_windows(120), 30.0, body.fingerprint)
    torch.manual_seed(0)
    return H4D(H4DConfig.narrow(), body, lmm)


def codes_for(model: H4D, batch: int = 2, seed: int = 0) -> Codes:
    g = torch.Generator().manual_seed(seed)
    return Codes(
        torch.randn(batch, 10, generator=g),
        0.3 * torch.randn(batch, 72, generator=g),
        torch.randn(batch, model.motion_dim, generator=g),
        torch.randn(batch, 128, generator=g),
    )


@pytest.mark.parametrize("stage", [1, 2])
def test_training_decode_matches_the_full_decode(model, stage):
    """The training estimates (no clothed body, a frame subset of offsets, a vertex subset)
    are slices of the full decode, not a second implementation drifting from it."""
    codes = codes_for(model)
    with torch.no_grad():
        ours = model.decode(codes, stage, with_clothed=False)
        ref = model.decode(codes, stage)
        ids = torch.tensor([0, 7, 100, model.body.num_vertices - 1])
        sub = model.decode(codes, stage, with_clothed=False, vertex_ids=ids)
    torch.testing.assert_close(sub.vertices_naked, ref.vertices_naked[:, :, ids])
    torch.testing.assert_close(sub.keypoints, ref.keypoints)
    torch.testing.assert_close(ours.vertices_naked, ref.vertices_naked)
    torch.testing.assert_close(ours.keypoints, ref.keypoints)
    torch.testing.assert_close(ours.poses, ref.poses)
    if stage == 2:
        torch.testing.assert_close(ours.offsets, ref.offsets, atol=1e-6, rtol=1e-5)
        frames = torch.tensor([2, 11, 29])
        with torch.no_grad():
            subset = model.decode(codes, 2, offset_frames=frames)
        assert subset.vertices_clothed is None
        torch.testing.assert_close(subset.offsets, ref.offsets[:, frames], atol=1e-6, rtol=1e-5)
        assert torch.equal(subset.offset_frames, frames)
    else:
        assert ours.offsets is None


def test_objective_equals_the_papers_loss(model):
    codes_batch = 2
    g = torch.Generator().manual_seed(3)
    points = 0.3 * torch.randn(codes_batch, 30, 32, 3, generator=g)
    betas = torch.randn(codes_batch, 10, generator=g)
    vertices = 0.1 * torch.randn(codes_batch, 30, model.body.num_vertices, 3, generator=g)
    offsets = 0.01 * torch.randn(codes_batch, 30, model.body.num_vertices, 3, generator=g)
    with torch.no_grad():
        for stage in (1, 2):
            ours = TrainingObjective(model, stage)(points, betas, vertices, offsets)
            codes = model.encode(points)
            decoded = model.decode(codes, stage)
            weights = model.config.stage1_loss if stage == 1 else model.config.stage2_loss
            ref = h4d_loss(codes, decoded, Targets(betas, vertices, offsets), weights)
            assert set(ours) == set(ref)
            for key in ref:
                torch.testing.assert_close(ours[key], ref[key], atol=1e-5, rtol=1e-5)
            assert ref["total"] > 1.0  # not a degenerate comparison


def test_stage1_trains_only_its_encoders(model):
    names = [n for n, _ in stage_parameters(model, 1)]
    assert names and all(n.startswith("encoder.") for n in names)
    assert any(n.startswith("encoder.shape_encoder") for n in names)
    assert any(n.startswith("encoder.pose_encoder") for n in names)
    assert any("motion_gru" in n for n in names) and any("frame_pointnet" in n for n in names)
    assert not any("aux_" in n for n in names)
    assert len(stage_parameters(model, 2)) == len(list(model.parameters()))


def test_bad_stage_and_weights(model):
    with pytest.raises(InputError, match="stage must be 1 or 2"):
        model.decode(codes_for(model), 3)
    broken = H4D(H4DConfig.narrow(stage2_loss=H4DConfig().stage1_loss), model.body, model.lmm)
    with pytest.raises(InputError, match="lmm_vertices must be 0"):
        TrainingObjective(broken, 2)


def test_metrics_in_millimetres():
    target = torch.zeros(2, 3, 5, 3)
    moved = target.clone()
    moved[..., 0] = 0.01  # every vertex 10 mm off
    assert torch.allclose(pve_mm(moved, target), torch.tensor([10.0, 10.0]))
    # a global shift does not change MPJPE (pelvis subtracted), but does change PVE
    assert torch.allclose(mpjpe_mm(moved, target), torch.zeros(2), atol=1e-4)
    bent = target.clone()
    bent[0, :, 1:, 1] = 0.02  # window 0: every keypoint but the pelvis 20 mm up
    assert torch.allclose(mpjpe_mm(bent, target), torch.tensor([16.0, 0.0]))  # 4 of 5 keypoints
    assert torch.allclose(offsets_l1_mm(moved * torch.tensor([1.0, -1.0, 1.0]), target), torch.full((2,), 10.0))
    with pytest.raises(InputError, match="PVE"):
        pve_mm(target, target[:, :2])


def test_offset_frames_are_evenly_spaced():
    assert evenly_spaced_frames(30, 4).tolist() == [0, 10, 19, 29]
    assert evenly_spaced_frames(30, 0) is None and evenly_spaced_frames(30, 30) is None


def test_lmm_fit_from_dataset(toy_dataset):
    root, inputs, _ = toy_dataset
    poses, fps, fingerprint = training_pose_windows(root)
    windows = np.load(root / "windows.npz")["train"]
    clip, start = windows[3]
    expected, _ = inputs.clips.window(int(clip), int(start), 30)
    np.testing.assert_array_equal(poses[3], expected)
    assert poses.shape == (len(windows), 30, 72) and fps == 30.0 and fingerprint == inputs.body.fingerprint
    lmm = fit_lmm_from_dataset(root, 0.95, 0.8)
    ref = LinearMotionModel.fit(poses, fps, fingerprint, 0.95, 0.8)
    assert (lmm.num_rot, lmm.num_body) == (ref.num_rot, ref.num_body)
    torch.testing.assert_close(lmm.components_body.abs(), ref.components_body.abs())
