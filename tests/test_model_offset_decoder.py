import pytest
import torch
import trimesh

from h4d.geometry.graph import ChebConv
from h4d.geometry.mesh_hierarchy import _to_torch_sparse, build_mesh_hierarchy, scaled_laplacian
from h4d.model.config import ShapeCompConfig
from h4d.model.group_norm import _VertexMajorGroupNorm, group_norm_vertex_major, group_norm_with_constant
from h4d.model.offset_decoder import GraphResBlock, OffsetDecoder, _norm, block_levels
from h4d.model.shape_comp import clothing_pose_features
from h4d.body.rotations import axis_angle_to_matrix


def test_block_levels_use_each_level_twice_coarse_to_fine():
    assert block_levels(8, 4) == [3, 3, 2, 2, 1, 1, 0, 0]
    assert block_levels(4, 4) == [3, 2, 1, 0]
    assert block_levels(6, 3) == [2, 2, 1, 1, 0, 0]


@pytest.mark.parametrize("channels, groups", [(96, 32), (544, 32), (16, 32), (40, 8)])
def test_vertex_major_group_norm_equals_torch(channels, groups):
    torch.manual_seed(0)
    norm = _norm(channels, groups)
    torch.nn.init.normal_(norm.weight)
    torch.nn.init.normal_(norm.bias)
    x = torch.randn(70, 3, channels) * 2 + 3  # a mean well away from 0 tests the variance formula
    expected = norm(x.permute(1, 2, 0)).permute(2, 0, 1)
    torch.testing.assert_close(group_norm_vertex_major(x, norm), expected, atol=1e-5, rtol=1e-5)


def test_vertex_major_chebconv_equals_batch_major():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    lap = _to_torch_sparse(scaled_laplacian(len(mesh.vertices), mesh.faces), torch.float32)
    conv = ChebConv(6, 4, 3)
    x = torch.randn(2, lap.shape[0], 6)
    torch.testing.assert_close(
        conv.forward_vertex_major(x.transpose(0, 1).contiguous(), lap).transpose(0, 1), conv(x, lap)
    )


def test_clothing_pose_features_are_the_14_rotation_matrices():
    poses = torch.randn(2, 3, 72) * 0.5
    features = clothing_pose_features(poses)
    assert features.shape == (2, 3, 126)
    left_hip = axis_angle_to_matrix(poses[1, 2, 3:6])  # joint 1, the first clothing joint
    torch.testing.assert_close(features[1, 2, :9], left_hip.reshape(9))
    right_elbow = axis_angle_to_matrix(poses[0, 1, 57:60])  # joint 19, the last one
    torch.testing.assert_close(features[0, 1, -9:], right_elbow.reshape(9))


def test_decoder_shapes_widths_and_independence_of_frames():
    torch.manual_seed(0)
    mesh = trimesh.creation.icosphere(subdivisions=3)  # 642 vertices
    hierarchy = build_mesh_hierarchy(mesh.vertices, mesh.faces, num_levels=4)
    config = ShapeCompConfig(
        coarse_channels=16, block_widths=(64, 64, 32, 32, 32, 32, 16, 16), latent_dim=24, norm_groups=8
    )
    decoder = OffsetDecoder(hierarchy, config, num_pose_features=126)
    assert decoder.fc.out_features == hierarchy.level_sizes[3] * 16
    assert [b.convs[2].out_channels for b in decoder.blocks] == list(config.block_widths)
    assert [b.convs[0].in_channels for b in decoder.blocks] == [
        16 + 32,
        64 + 32,
        64 + 32,
        32 + 32,
        32 + 32,
        32 + 32,
        32 + 32,
        16 + 32,
    ]
    assert [tuple(c.order for c in b.convs) for b in decoder.blocks] == [(1, 2, 1)] * 8
    latent, pose = torch.randn(3, 24), torch.randn(3, 126)
    offsets = decoder(latent, pose)
    assert offsets.shape == (3, 642, 3)
    torch.testing.assert_close(decoder(latent[1:2], pose[1:2]), offsets[1:2], atol=1e-4, rtol=1e-4)
    # the learned per-vertex bias is added as is
    with torch.no_grad():
        decoder.vertex_bias[5] += torch.tensor([1.0, 2.0, 3.0])
    torch.testing.assert_close(decoder(latent, pose)[:, 5] - offsets[:, 5], torch.tensor([[1.0, 2.0, 3.0]] * 3))


@pytest.mark.parametrize("channels, groups, affine", [(64, 32, True), (48, 8, True), (16, 16, False), (40, 8, True)])
def test_vertex_major_group_norm_gradients_equal_torch(channels, groups, affine):
    """The hand-written backward against autograd through nn.GroupNorm, in float64 (tight)
    and float32 (the decoder's dtype), with a mean far from 0 and an uneven upstream."""
    torch.manual_seed(1)
    for dtype, tol in ((torch.float64, 1e-10), (torch.float32, 2e-4)):
        norm = torch.nn.GroupNorm(groups, channels, affine=affine).to(dtype)
        if affine:
            torch.nn.init.normal_(norm.weight)
            torch.nn.init.normal_(norm.bias)
        x = (torch.randn(40, 3, channels, dtype=dtype) * 1.5 + 2).requires_grad_(True)
        upstream = torch.randn(40, 3, channels, dtype=dtype) * torch.linspace(0.1, 3, channels, dtype=dtype)
        inputs = [x, norm.weight, norm.bias] if affine else [x]
        ours = torch.autograd.grad((group_norm_vertex_major(x, norm) * upstream).sum(), inputs)
        ref = torch.autograd.grad((norm(x.permute(1, 2, 0)).permute(2, 0, 1) * upstream).sum(), inputs)
        for a, b in zip(ours, ref):
            torch.testing.assert_close(a, b, atol=tol, rtol=tol)


def test_vertex_major_group_norm_gradcheck_and_frozen_parameters():
    torch.manual_seed(2)
    norm = torch.nn.GroupNorm(4, 8).double()
    torch.nn.init.normal_(norm.weight)
    x = torch.randn(7, 2, 8, dtype=torch.float64, requires_grad=True)
    weight = norm.weight.detach().clone().requires_grad_(True)
    bias = norm.bias.detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(
        lambda x, w, b: _VertexMajorGroupNorm.apply(x, x.new_zeros(2, 0), w, b, 4, 1e-5)[0], (x, weight, bias)
    )
    # frozen parameters (auto-decoding): only x gets a gradient, and it is the same one
    norm.weight.requires_grad_(False)
    norm.bias.requires_grad_(False)
    (gx,) = torch.autograd.grad((group_norm_vertex_major(x, norm) ** 2).sum(), [x])
    (ref,) = torch.autograd.grad((norm(x.permute(1, 2, 0)).permute(2, 0, 1) ** 2).sum(), [x])
    torch.testing.assert_close(gx, ref)
    with pytest.raises(ValueError, match="features"):
        group_norm_vertex_major(torch.randn(7, 8), norm)


@pytest.mark.parametrize("own, constant, groups", [(32, 32, 8), (12, 8, 4), (128, 32, 8), (3, 5, 2)])
def test_group_norm_with_constant_equals_norm_of_the_concatenation(own, constant, groups):
    """Features plus channels that are the same on every vertex (the pose embedding), groups
    straddling the boundary included (12 + 8 in 4 groups of 5): forward and every gradient
    equal nn.GroupNorm of the materialised concatenation."""
    torch.manual_seed(3)
    norm = torch.nn.GroupNorm(groups, own + constant).double()
    torch.nn.init.normal_(norm.weight)
    torch.nn.init.normal_(norm.bias)
    x = (torch.randn(50, 3, own, dtype=torch.float64) * 2 + 1).requires_grad_(True)
    c = (torch.randn(3, constant, dtype=torch.float64) - 0.5).requires_grad_(True)
    up_x = torch.randn(50, 3, own, dtype=torch.float64)
    up_c = torch.randn(3, constant, dtype=torch.float64)
    out_x, out_c = group_norm_with_constant(x, c, norm)
    full = torch.cat([x, c[None].expand(50, -1, -1)], dim=-1)
    ref = norm(full.permute(1, 2, 0)).permute(2, 0, 1)
    torch.testing.assert_close(out_x, ref[..., :own])
    torch.testing.assert_close(out_c, ref[0, :, own:])
    torch.testing.assert_close(ref[..., own:], out_c[None].expand(50, -1, -1))  # the same on every vertex
    # the constant part's upstream gradient stands for its V copies: spread it evenly
    ours = torch.autograd.grad((out_x * up_x).sum() + (out_c * up_c).sum(), [x, c, norm.weight, norm.bias])
    spread = torch.cat([up_x, (up_c / 50)[None].expand(50, -1, -1)], dim=-1)
    theirs = torch.autograd.grad((ref * spread).sum(), [x, c, norm.weight, norm.bias])
    for a, b in zip(ours, theirs):
        torch.testing.assert_close(a, b, atol=1e-10, rtol=1e-10)
    assert torch.autograd.gradcheck(
        lambda x, c: torch.cat([t.reshape(-1) for t in group_norm_with_constant(x, c, norm)]),
        (x[:6].detach().requires_grad_(True), c.detach().requires_grad_(True)),
    )
    with pytest.raises(ValueError, match="constant"):
        group_norm_with_constant(x, c[:, :-1], norm)


@pytest.mark.parametrize("orders, channels, out", [((1, 2, 1), 24, 32), ((2, 2, 1), 24, 32), ((1, 2, 1), 8, 16)])
def test_block_with_constant_channels_equals_the_concatenated_input(orders, channels, out):
    """A block given the pose embedding as (B, E) computes what it computes on the
    materialised [features, embedding on every vertex] input: outputs and gradients for the
    features, the embedding and every weight (the fast path for 1-term first convs, the
    concatenating fallback otherwise; 8 + 8 -> 16 has no shortcut and also falls back)."""
    torch.manual_seed(4)
    mesh = trimesh.creation.icosphere(subdivisions=2)
    lap = _to_torch_sparse(scaled_laplacian(len(mesh.vertices), mesh.faces), torch.float64)
    block = GraphResBlock(channels + 8, out, orders, groups=8).double()
    for p in block.parameters():
        torch.nn.init.normal_(p, std=0.3)
    x = torch.randn(lap.shape[0], 3, channels, dtype=torch.float64, requires_grad=True)
    emb = torch.randn(3, 8, dtype=torch.float64, requires_grad=True)
    upstream = torch.randn(lap.shape[0], 3, out, dtype=torch.float64)
    params = list(block.parameters())
    fast = block(x, lap, constant=emb)
    grads_fast = torch.autograd.grad((fast * upstream).sum(), [x, emb] + params)
    full = block(torch.cat([x, emb[None].expand(lap.shape[0], -1, -1)], dim=-1), lap)
    grads_full = torch.autograd.grad((full * upstream).sum(), [x, emb] + params)
    torch.testing.assert_close(fast, full, atol=1e-10, rtol=1e-10)
    for a, b in zip(grads_fast, grads_full):
        torch.testing.assert_close(a, b, atol=1e-9, rtol=1e-9)
