"""Yaw augmentation: the turned window is one the body model reproduces exactly."""

import math

import torch

from h4d.data.dataset import Batch
from h4d.train.augment import augment_yaw, yaw_matrices


def test_yaw_matrix_turns_forward_towards_plus_x():
    rotation = yaw_matrices(torch.tensor([math.pi / 2]))[0]
    assert torch.allclose(rotation @ torch.tensor([0.0, 0.0, 1.0]), torch.tensor([1.0, 0.0, 0.0]), atol=1e-6)
    assert torch.allclose(rotation @ torch.tensor([0.0, 1.0, 0.0]), torch.tensor([0.0, 1.0, 0.0]))


def test_turned_batch_is_reproduced_by_the_body(toy_body):
    torch.manual_seed(0)
    b, t = 3, 4
    betas = torch.randn(b, toy_body.num_betas)
    poses = torch.randn(b, t, 72) * 0.3
    out = toy_body.forward_sequence(betas, poses)
    batch = Batch(
        points=out.vertices[:, :, ::3].clone(),
        betas=betas,
        poses=poses,
        vertices_naked=out.vertices,
        offsets=torch.zeros_like(out.vertices),
        keypoints=out.keypoints,
    )
    turned = augment_yaw(batch, torch.tensor([0.3, 2.5, -3.0]))
    again = toy_body.forward_sequence(betas, turned.poses)
    assert (again.vertices - turned.vertices_naked).abs().max() < 1e-5
    assert (again.keypoints - turned.keypoints).abs().max() < 1e-5
    assert (turned.points - again.vertices[:, :, ::3]).abs().max() < 1e-5
    # heights are kept, the body really turned, betas and canonical offsets untouched
    assert torch.allclose(turned.points[..., 1], batch.points[..., 1])
    assert (turned.points - batch.points).abs().max() > 0.05
    assert turned.betas is betas and turned.offsets is batch.offsets
