import pytest
import torch
import trimesh

from h4d.geometry.graph import ChebConv
from h4d.geometry.mesh_hierarchy import _to_torch_sparse, scaled_laplacian


@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_chebconv_equals_dense_reference(order):
    torch.manual_seed(0)
    mesh = trimesh.creation.icosphere(subdivisions=2)
    lap_sp = scaled_laplacian(len(mesh.vertices), mesh.faces)
    lap = _to_torch_sparse(lap_sp, torch.float64)
    lap_dense = torch.as_tensor(lap_sp.toarray())
    conv = ChebConv(5, 7, order).double()
    x = torch.randn(3, lap.shape[0], 5, dtype=torch.float64)
    # reference: explicit Chebyshev polynomials T_k(L) as dense matrices
    polys = [torch.eye(lap.shape[0], dtype=torch.float64), lap_dense]
    while len(polys) < order:
        polys.append(2 * lap_dense @ polys[-1] - polys[-2])
    weight = conv.weight.reshape(order, 5, 7)
    expected = sum(polys[k] @ x @ weight[k] for k in range(order)) + conv.bias
    torch.testing.assert_close(conv(x, lap), expected, rtol=1e-10, atol=1e-10)


def test_chebconv_gradients_and_batch_independence():
    mesh = trimesh.creation.icosphere(subdivisions=1)
    lap = _to_torch_sparse(scaled_laplacian(len(mesh.vertices), mesh.faces), torch.float32)
    conv = ChebConv(4, 2, 3)
    x = torch.randn(2, lap.shape[0], 4, requires_grad=True)
    y = conv(x, lap)
    torch.testing.assert_close(y[1:], conv(x[1:], lap))  # batch items do not mix
    y.square().sum().backward()
    assert x.grad.abs().sum() > 0 and conv.weight.grad.abs().sum() > 0
    with pytest.raises(ValueError):
        conv(x, None)
