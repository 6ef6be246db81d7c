import pytest
import torch

from h4d.errors import InputError
from h4d.model.config import LossWeights
from h4d.model.h4d import Codes, Decoded
from h4d.model.losses import Targets, h4d_loss, shape_l2, vertex_l1


def test_vertex_l1_is_the_per_vertex_l1_norm_averaged_over_frames_and_vertices():
    pred = torch.zeros(2, 3, 4, 3)
    target = torch.zeros(2, 3, 4, 3)
    pred[1, 2, 3] = torch.tensor([1.0, -2.0, 2.0])  # |.|_1 = 5 at one of 2*3*4 vertices
    assert vertex_l1(pred, target).item() == pytest.approx(5.0 / 24)
    with pytest.raises(InputError):
        vertex_l1(pred, target[:, :2])


def test_shape_l2_is_the_squared_norm_averaged_over_the_batch():
    c_s = torch.tensor([[3.0, 4.0], [0.0, 0.0]])
    assert shape_l2(c_s, torch.zeros(2, 2)).item() == pytest.approx(12.5)


def decoded(v: torch.Tensor, offsets: torch.Tensor | None, lmm: torch.Tensor | None) -> Decoded:
    b, t = v.shape[:2]
    return Decoded(
        poses_lmm=torch.zeros(b, t, 72),
        poses=torch.zeros(b, t, 72),
        offsets=offsets,
        vertices_naked=v,
        vertices_clothed=None,
        vertices_lmm=lmm,
        joints=torch.zeros(b, t, 24, 3),
        keypoints=torch.zeros(b, t, 45, 3),
    )


def test_stage_weights_follow_the_paper():
    assert LossWeights.stage(1) == LossWeights(shape=1, lmm_vertices=1, motion_vertices=0, offsets=0)
    assert LossWeights.stage(2) == LossWeights(shape=1, lmm_vertices=0, motion_vertices=1, offsets=30)
    codes = Codes(torch.ones(1, 10), torch.zeros(1, 72), torch.zeros(1, 5), torch.zeros(1, 128))
    targets = Targets(betas=torch.zeros(1, 10), vertices=torch.zeros(1, 2, 3, 3), offsets=torch.zeros(1, 2, 3, 3))
    v = torch.full((1, 2, 3, 3), 0.1)  # per-vertex L1 = 0.3
    off = torch.full((1, 2, 3, 3), 0.01)  # per-vertex L1 = 0.03
    stage2 = h4d_loss(codes, decoded(v, off, None), targets, LossWeights.stage(2))
    assert stage2["total"].item() == pytest.approx(10.0 + 0.3 + 30 * 0.03)
    assert set(stage2) == {"shape", "motion_vertices", "offsets", "total"}
    stage1 = h4d_loss(codes, decoded(v, None, v), targets, LossWeights.stage(1))
    assert stage1["total"].item() == pytest.approx(10.3)
    with pytest.raises(InputError, match="offset"):
        h4d_loss(codes, decoded(v, None, None), targets, LossWeights.stage(2))
    with pytest.raises(InputError, match="with_lmm_body"):
        h4d_loss(codes, decoded(v, off, None), targets, LossWeights(lmm_vertices=1.0))
    with pytest.raises(InputError, match="stage"):
        LossWeights.stage(3)
