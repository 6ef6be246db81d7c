import pytest
import torch

from h4d.errors import InputError
from h4d.model.config import H4DConfig
from h4d.model.encoders import CompositionalEncoder


def tiny_config(**overrides) -> H4DConfig:
    return H4DConfig.narrow(**overrides)


@pytest.fixture(scope="module")
def encoder():
    torch.manual_seed(0)
    return CompositionalEncoder(tiny_config(), motion_dim=17).eval()


@pytest.mark.parametrize("num_points", [1, 17, 300])
def test_codes_have_the_reference_sizes_for_any_point_count(encoder, num_points):
    c_s, c_p, c_m, c_a, frame_rotations = encoder(torch.randn(2, 30, num_points, 3))
    assert c_s.shape == (2, 10) and c_p.shape == (2, 72) and c_m.shape == (2, 17) and c_a.shape == (2, 128)
    assert frame_rotations is None  # no per-frame pose head in this config


def test_point_order_within_a_frame_does_not_matter(encoder):
    torch.manual_seed(1)
    points = torch.randn(1, 30, 64, 3)
    shuffled = torch.stack([points[0, t, torch.randperm(64)] for t in range(30)])[None]
    for a, b in zip(encoder(points)[:4], encoder(shuffled)[:4]):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_frame_order_matters_and_only_frame_0_drives_shape_and_pose(encoder):
    torch.manual_seed(2)
    points = torch.randn(1, 30, 64, 3)
    changed = points.clone()
    changed[:, 1:] = changed[:, 1:].flip(1)  # same frame 0, other frames reversed
    c_s, c_p, c_m, c_a, _ = encoder(points)
    c_s2, c_p2, c_m2, c_a2, _ = encoder(changed)
    torch.testing.assert_close(c_s, c_s2)
    torch.testing.assert_close(c_p, c_p2)
    assert (c_m - c_m2).abs().max() > 1e-4 and (c_a - c_a2).abs().max() > 1e-4


def test_batch_items_are_independent(encoder):
    torch.manual_seed(3)
    points = torch.randn(3, 30, 40, 3)
    for whole, single in zip(encoder(points)[:4], encoder(points[1:2])[:4]):
        torch.testing.assert_close(whole[1:2], single, atol=1e-5, rtol=1e-5)


def test_pointnet_temporal_encoder_ablation():
    torch.manual_seed(0)
    encoder = CompositionalEncoder(tiny_config(temporal_encoder="pointnet"), motion_dim=9)
    c_s, c_p, c_m, c_a, frame_rotations = encoder(torch.randn(2, 30, 50, 3))
    assert c_m.shape == (2, 9) and c_a.shape == (2, 128) and frame_rotations is None
    # it reads point i of every frame together: shuffling one frame changes the codes
    points = torch.randn(1, 30, 50, 3)
    shuffled = points.clone()
    shuffled[0, 5] = shuffled[0, 5, torch.randperm(50)]
    assert (encoder(points)[2] - encoder(shuffled)[2]).abs().max() > 1e-6
    with pytest.raises(InputError):
        tiny_config(temporal_encoder="lstm")


@pytest.mark.parametrize(
    "points, message",
    [
        (torch.zeros(2, 30, 10), r"\(B, T, N, 3\)"),
        (torch.zeros(2, 30, 10, 2), r"\(B, T, N, 3\)"),
        (torch.zeros(2, 29, 10, 3), "30 frames"),
        (torch.zeros(2, 30, 0, 3), "at least one"),
        (torch.full((1, 30, 4, 3), float("nan")), "NaN"),
    ],
)
def test_bad_point_clouds_raise_input_errors(encoder, points, message):
    with pytest.raises(InputError, match=message):
        encoder(points)
