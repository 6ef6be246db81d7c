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
    c_s, c_p, c_m, c_a, frame_rotations, _ = encoder(torch.randn(2, 30, num_points, 3))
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
    c_s, c_p, c_m, c_a, _, _ = encoder(points)
    c_s2, c_p2, c_m2, c_a2, _, _ = encoder(changed)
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
    c_s, c_p, c_m, c_a, frame_rotations, _ = encoder(torch.randn(2, 30, 50, 3))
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


def _part_encoder(**encoder_overrides):
    from h4d.body.joints import SMPL_PARENTS
    from h4d.model.config import EncoderConfig

    encoder = EncoderConfig(
        spatial_hidden=16,
        frame_hidden=16,
        frame_feature=32,
        gru_hidden=32,
        frame_pose_head=True,
        part_head=True,
        pose_from_frames=True,
        **encoder_overrides,
    )
    torch.manual_seed(0)
    return CompositionalEncoder(tiny_config(encoder=encoder), motion_dim=11, parents=SMPL_PARENTS).eval()


def test_part_head_rotations_start_as_the_fit_of_its_own_estimates():
    from h4d.body.joints import SMPL_PARENTS
    from h4d.body.rotations import matrix_to_axis_angle
    from h4d.model.part_rotations import part_rotations

    encoder = _part_encoder()
    points = torch.randn(2, 30, 200, 3) * 0.4
    out = encoder(points)
    estimates = out.point_estimates
    assert estimates.part_logits.shape == (2, 30, 200, 24) and estimates.canonical.shape == (2, 30, 200, 3)
    assigned = torch.nn.functional.one_hot(estimates.part_logits.argmax(-1), 24).float()
    fitted = part_rotations(
        points.reshape(60, 200, 3), estimates.canonical.reshape(60, 200, 3), assigned.reshape(60, 200, 24), SMPL_PARENTS
    ).reshape(2, 30, 24, 3, 3)
    # the residual rotation starts at exactly the identity
    torch.testing.assert_close(out.frame_rotations, fitted, atol=1e-5, rtol=0)
    # c_p is frame 0 of those rotations, and there is no separate initial-pose network
    torch.testing.assert_close(
        out.c_p, matrix_to_axis_angle(out.frame_rotations[:, 0]).reshape(2, 72), atol=1e-5, rtol=0
    )
    assert encoder.pose_encoder is None


def test_part_head_gradients_reach_the_per_point_layers_but_not_through_the_fit():
    encoder = _part_encoder().train()
    out = encoder(torch.randn(1, 30, 64, 3) * 0.4)
    # a loss on the rotations alone trains the residual read-out, not the per-point head
    out.frame_rotations[..., 0, 1].sum().backward(retain_graph=True)  # (a sum of squares of rotations is constant)
    head = encoder.temporal.part_head
    assert head.out.weight.grad is None
    assert encoder.temporal.frame_pose_residual.weight.grad.abs().sum() > 0
    (out.point_estimates.part_logits.square().sum() + out.point_estimates.canonical.square().sum()).backward()
    assert head.out.weight.grad.abs().sum() > 0
    assert encoder.temporal.frame_pointnet.fc_pos.weight.grad.abs().sum() > 0


def test_part_head_needs_the_kinematic_tree_and_a_per_frame_pose_head():
    from h4d.model.config import EncoderConfig

    with pytest.raises(InputError, match="kinematic tree"):
        CompositionalEncoder(tiny_config(encoder=EncoderConfig(frame_pose_head=True, part_head=True)), motion_dim=5)
    with pytest.raises(InputError, match="frame_pose_head"):
        tiny_config(encoder=EncoderConfig(part_head=True))
    with pytest.raises(InputError, match="frame_pose_head"):
        tiny_config(encoder=EncoderConfig(pose_from_frames=True))


def test_part_head_with_global_context_sees_the_whole_frame():
    from h4d.model.encoders import PointPartHead

    torch.manual_seed(0)
    features, points = torch.rand(2, 50, 16), torch.randn(2, 50, 3)
    local, pooled = PointPartHead(16, 8, 24, layers=3), PointPartHead(16, 8, 24, layers=3, use_global=True)
    assert len(local.deeper) == 2 and local.out.out_features == 27
    moved = features.clone()
    moved[:, 1:] += 1.0  # every point but the first changes
    for head, depends in ((local, False), (pooled, True)):
        logits, canonical = head(features, points)
        assert logits.shape == (2, 50, 24) and canonical.shape == (2, 50, 3)
        again = head(moved, points)[0][:, 0]
        assert (not torch.allclose(again, logits[:, 0])) == depends
    # the pooled term is the max over the frame's points: order-free
    order = torch.randperm(50)
    torch.testing.assert_close(pooled(features[:, order], points[:, order])[0], pooled(features, points)[0][:, order])
