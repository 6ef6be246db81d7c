"""The data loader's fused Warp sampler draws the same distribution as the torch reference."""

import pytest
import torch

from h4d.data.fast_sampling import sample_points
from h4d.geometry.sampling import face_areas

pytest.importorskip("warp")


def _frames() -> tuple[torch.Tensor, torch.Tensor]:
    """Three frames of four disjoint right triangles (legs along x and y, 3 m apart) whose
    area ratios differ per frame."""
    base = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    scales = torch.tensor([[1.0, 1.0, 1.0, 1.0], [2.0, 1.0, 0.5, 1.0], [1.0, 1.5, 1.0, 0.5]])
    verts = torch.stack(
        [torch.cat([base * s.sqrt() + torch.tensor([3.0 * k, 0, 0]) for k, s in enumerate(row)]) for row in scales]
    )
    return verts, torch.arange(12).reshape(4, 3)


def test_warp_points_follow_each_frames_areas_and_lie_on_faces():
    verts, faces = _frames()
    n = 60_000
    pts = sample_points(verts, faces, n, torch.Generator().manual_seed(0), backend="warp")
    assert pts.shape == (3, n, 3) and pts.dtype == torch.float32
    face = (pts[..., 0] // 3).long()  # triangle k spans x in [3k, 3k + leg]
    local = pts[..., :2] - torch.stack([3.0 * face.float(), torch.zeros_like(face.float())], -1)
    areas = face_areas(verts, faces)
    for b in range(3):
        legs = verts[b, faces[face[b], 1], 0] - verts[b, faces[face[b], 0], 0]  # (n,) leg length of its face
        u, v = local[b, :, 0] / legs, local[b, :, 1] / legs
        assert (u >= -1e-5).all() and (v >= -1e-5).all() and (u + v <= 1 + 1e-5).all()
        assert pts[b, :, 2].abs().max() < 1e-6
        assert abs((u > 0.5).float().mean().item() - 0.25) < 0.01  # uniform inside the triangle
        counts = torch.bincount(face[b], minlength=4).double()
        expected = n * areas[b].double() / areas[b].sum()
        chi2 = ((counts - expected) ** 2 / expected).sum().item()
        assert chi2 < 20.0, (b, counts, expected)  # 3 dof: P(chi2 > 20) < 2e-4
    # points come in random order, not grouped by face
    position = torch.arange(n, dtype=torch.float64)
    assert abs(torch.corrcoef(torch.stack([position, face[0].double()]))[0, 1].item()) < 0.03


def test_warp_sampler_is_seeded_and_falls_back():
    verts, faces = _frames()
    a = sample_points(verts, faces, 500, torch.Generator().manual_seed(3), backend="warp")
    b = sample_points(verts, faces, 500, torch.Generator().manual_seed(3), backend="warp")
    c = sample_points(verts, faces, 500, torch.Generator().manual_seed(4), backend="warp")
    assert torch.equal(a, b) and not torch.allclose(a, c)
    assert not torch.equal(a[0], a[1])  # frames draw independently
    # a mesh that needs gradients goes to the differentiable torch reference
    v = verts.clone().requires_grad_(True)
    sample_points(v, faces, 100, torch.Generator().manual_seed(3)).sum().backward()
    assert v.grad is not None and v.grad.abs().sum() > 0
    with pytest.raises(RuntimeError):
        sample_points(v, faces, 100, backend="warp")


@pytest.mark.parametrize("backend", ["warp", "torch"])
def test_each_point_is_the_barycentric_blend_of_its_reported_face(backend):
    from h4d.data.fast_sampling import sample_points_full

    verts, faces = _frames()
    samples = sample_points_full(verts, faces, 500, torch.Generator().manual_seed(1), backend=backend)
    assert samples.face_ids.shape == (3, 500) and samples.barycentrics.shape == (3, 500, 3)
    corners = torch.stack([verts[b, faces[samples.face_ids[b]]] for b in range(3)])  # (3, n, 3 corners, 3)
    blended = (corners * samples.barycentrics[..., None]).sum(-2)
    torch.testing.assert_close(blended, samples.points, atol=1e-5, rtol=0)
    assert (samples.barycentrics >= -1e-6).all()
    torch.testing.assert_close(samples.barycentrics.sum(-1), torch.ones(3, 500))
