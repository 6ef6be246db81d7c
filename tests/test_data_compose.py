"""One-pass posing (h4d.data.compose) must equal the body model's own forward."""

import numpy as np
import pytest
import torch

from conftest import make_toy_body_arrays, toy_pose_offsets
from h4d.body.model import BodyModel
from h4d.data.compose import pose_naked_and_clothed, pose_window


def _check_against_body(body: BodyModel, T: int = 7, seed: int = 0) -> None:
    g = torch.Generator().manual_seed(seed)
    betas = torch.randn(10, generator=g)
    poses = 0.5 * torch.randn(T, 72, generator=g)
    offsets_t = 0.02 * torch.randn(T, body.num_vertices, 3, generator=g)
    naked, clothed, keypoints = pose_naked_and_clothed(body, betas, poses, offsets_t)
    ref_naked = body(betas=betas[None].expand(T, -1), pose=poses)
    ref_clothed = body(betas=betas[None].expand(T, -1), pose=poses, offsets=offsets_t)
    assert torch.allclose(naked, ref_naked.vertices, atol=2e-6)
    assert torch.allclose(clothed, ref_clothed.vertices, atol=2e-6)
    assert torch.allclose(keypoints, ref_naked.keypoints, atol=2e-6)
    assert torch.allclose(keypoints, ref_clothed.keypoints, atol=2e-6)  # clothing never moves keypoints
    assert (clothed - naked).abs().max() > 1e-3  # the offsets were applied


@torch.no_grad()
def test_matches_the_shipped_body():
    _check_against_body(BodyModel.load("open-smpl-lite"))


@torch.no_grad()
def test_matches_a_body_with_pose_blend_shapes():
    arrays = make_toy_body_arrays()
    arrays["posedirs"] = np.random.default_rng(1).normal(0, 0.01, arrays["posedirs"].shape)
    body = BodyModel(arrays, name="toy-posedirs")
    assert body.has_posedirs
    _check_against_body(body, seed=3)


def test_pose_window_shapes_and_checks(toy_body):
    T, V = 5, toy_body.num_vertices
    poses = 0.3 * torch.randn(T, 72, generator=torch.Generator().manual_seed(2))
    offsets = 0.01 * torch.ones(V, 3)
    out = pose_window(toy_body, toy_pose_offsets, 0, torch.zeros(10), offsets, poses)
    assert {k: tuple(v.shape) for k, v in out.items()} == {
        "vertices_naked": (T, V, 3),
        "vertices_clothed": (T, V, 3),
        "offsets": (T, V, 3),
        "keypoints": (T, 45, 3),
    }
    with pytest.raises(ValueError):
        pose_window(toy_body, lambda i, o, p: o[None], 0, torch.zeros(10), offsets, poses)  # (1, V, 3), not (T, V, 3)
