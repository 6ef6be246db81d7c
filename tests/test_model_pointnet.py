import pytest
import torch

from h4d.model.pointnet import ResnetBlockFC, ResnetPointNet, ShallowPointNet, linear_on_pool_concat


def concat(features: torch.Tensor) -> torch.Tensor:
    return torch.cat([features, features.max(dim=1, keepdim=True).values.expand_as(features)], dim=-1)


def test_split_linear_equals_the_concatenated_form():
    torch.manual_seed(0)
    layer = torch.nn.Linear(16, 5)
    x = torch.randn(3, 40, 8)
    torch.testing.assert_close(linear_on_pool_concat(layer, x, x.max(1, keepdim=True).values), layer(concat(x)))


@pytest.mark.parametrize("size_in, size_out", [(16, 8), (16, 16)])
def test_block_pool_concat_path_equals_forward_on_the_concatenation(size_in, size_out):
    torch.manual_seed(1)
    block = ResnetBlockFC(size_in, size_out)
    x = torch.randn(2, 30, size_in // 2, requires_grad=True)
    expected = block(concat(x))
    got = block.forward_pool_concat(x, x.max(1, keepdim=True).values)
    torch.testing.assert_close(got, expected, atol=1e-6, rtol=1e-5)
    # gradients agree too (the max selects the same points either way)
    (g1,) = torch.autograd.grad(expected.sum(), x)
    (g2,) = torch.autograd.grad(got.sum(), x)
    torch.testing.assert_close(g1, g2, atol=1e-5, rtol=1e-5)


def reference_resnet_pointnet(net: ResnetPointNet, points: torch.Tensor) -> torch.Tensor:
    features = net.blocks[0](net.fc_pos(points))
    for block in net.blocks[1:]:
        features = block(concat(features))
    return net.fc_c(torch.relu(features.max(dim=1).values))


def reference_shallow_pointnet(net: ShallowPointNet, points: torch.Tensor) -> torch.Tensor:
    features = net.layers[0](torch.relu(net.fc_pos(points)))
    for layer in net.layers[1:]:
        features = layer(torch.relu(concat(features)))
    return net.fc_c(torch.relu(features.max(dim=1).values))


def test_networks_equal_their_concatenating_reference():
    torch.manual_seed(2)
    points = torch.randn(2, 77, 3)
    resnet = ResnetPointNet(10, hidden=16)
    shallow = ShallowPointNet(12, hidden=16)
    torch.testing.assert_close(resnet(points), reference_resnet_pointnet(resnet, points), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(shallow(points), reference_shallow_pointnet(shallow, points), atol=1e-5, rtol=1e-5)
    assert resnet.fc_pos.in_features == 3 and resnet.fc_pos.out_features == 32 and len(resnet.blocks) == 5


def test_local_patch_is_a_max_over_neighbour_offsets_and_starts_switched_off():
    from h4d.geometry.knn import neighbour_indices
    from h4d.model.pointnet import LOCAL_SCALE_M

    torch.manual_seed(0)
    plain = ShallowPointNet(16, hidden=8, pool_width=12)
    local = ShallowPointNet(16, hidden=8, pool_width=12, local_k=4, local_width=5)
    local.load_state_dict(plain.state_dict(), strict=False)  # a warm start from a network without it
    points = torch.randn(2, 40, 3)
    # the mix starts at zero: the same network as before
    torch.testing.assert_close(local(points), plain(points))
    patch = local.local_patch(points)  # (2, 40, 5)
    idx = neighbour_indices(points, 4)
    offsets = points[torch.arange(2)[:, None, None], idx] - points[:, :, None]  # (2, 40, 4, 3)
    torch.testing.assert_close(patch, local.local(offsets / LOCAL_SCALE_M).max(dim=2).values, atol=1e-5, rtol=0)
    # order-free, and once the mix is trained the output depends on it
    order = torch.randperm(40)
    torch.testing.assert_close(local.local_patch(points[:, order]), patch[:, order], atol=1e-6, rtol=0)
    torch.nn.init.normal_(local.local_out.weight)
    assert not torch.allclose(local(points), plain(points))
    local(points).sum().backward()
    assert local.local.weight.grad.abs().sum() > 0
