import pytest
import torch

from h4d.errors import InputError
from h4d.geometry.sampling import alias_table, draw_faces, face_areas, sample_surface, sample_surface_full


def _uneven_mesh() -> tuple[torch.Tensor, torch.Tensor]:
    """Four disjoint triangles whose areas differ by up to 16x, in two batch poses."""
    tris = []
    for k, scale in enumerate([0.25, 0.5, 1.0, 2.0]):
        base = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.3]]) * scale
        tris.append(base + torch.tensor([3.0 * k, 0.0, 0.0]))
    verts = torch.cat(tris)[None]  # (1, 12, 3)
    faces = torch.arange(12).reshape(4, 3)
    # second batch element: stretch along y so the area ratios change
    verts = torch.cat([verts, verts * torch.tensor([1.0, 3.0, 1.0])])
    return verts, faces


def test_face_counts_follow_area():
    verts, faces = _uneven_mesh()
    n = 200_000
    out = sample_surface_full(verts, faces, n, torch.Generator().manual_seed(0))
    areas = face_areas(verts, faces)
    for b in range(verts.shape[0]):
        counts = torch.bincount(out.face_ids[b], minlength=faces.shape[0]).double()
        expected = n * areas[b].double() / areas[b].sum()
        chi2 = ((counts - expected) ** 2 / expected).sum().item()
        # 3 degrees of freedom: P(chi2 > 20) < 2e-4 for a correct sampler
        assert chi2 < 20.0, (counts, expected)


def test_uniform_within_a_face():
    # on one right triangle, the fraction of points with u > 1/2 must be 1/4 (area ratio)
    verts = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    faces = torch.tensor([[0, 1, 2]])
    pts = sample_surface(verts, faces, 100_000, torch.Generator().manual_seed(1))
    frac = (pts[0, :, 0] > 0.5).double().mean().item()
    assert abs(frac - 0.25) < 0.01
    frac_mid = ((pts[0, :, 0] + pts[0, :, 1]) < 0.5).double().mean().item()
    assert abs(frac_mid - 0.25) < 0.01


def test_points_lie_on_their_faces():
    verts, faces = _uneven_mesh()
    out = sample_surface_full(verts, faces, 5000, torch.Generator().manual_seed(2))
    assert out.points.shape == (2, 5000, 3)
    assert (out.barycentrics >= -1e-6).all()
    assert torch.allclose(out.barycentrics.sum(-1), torch.ones(2, 5000), atol=1e-5)
    tri = verts[torch.arange(2)[:, None, None], faces[out.face_ids]]  # (B, n, 3, 3)
    normal = torch.linalg.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0], dim=-1)
    normal = normal / normal.norm(dim=-1, keepdim=True)
    plane_dist = ((out.points - tri[:, :, 0]) * normal).sum(-1).abs()
    assert plane_dist.max() < 1e-5
    recon = (out.barycentrics.unsqueeze(-1) * tri).sum(2)
    assert torch.allclose(recon, out.points, atol=1e-5)


def test_seeded_and_differentiable():
    verts, faces = _uneven_mesh()
    a = sample_surface(verts, faces, 100, torch.Generator().manual_seed(5))
    b = sample_surface(verts, faces, 100, torch.Generator().manual_seed(5))
    c = sample_surface(verts, faces, 100, torch.Generator().manual_seed(6))
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)
    v = verts.clone().requires_grad_(True)
    sample_surface(v, faces, 100, torch.Generator().manual_seed(5)).sum().backward()
    assert v.grad is not None and v.grad.abs().sum() > 0


def test_zero_area_faces_are_never_drawn():
    verts, faces = _uneven_mesh()
    verts = verts.clone()
    verts[:, 3:6] = verts[:, 3:4]  # collapse face 1 to a point
    out = sample_surface_full(verts, faces, 20_000, torch.Generator().manual_seed(3))
    assert not (out.face_ids == 1).any()


@pytest.mark.parametrize(
    "verts, faces, n",
    [
        (torch.zeros(4, 3), torch.tensor([[0, 1, 2]]), 10),  # missing batch dim
        (torch.rand(1, 4, 3), torch.zeros(0, 3, dtype=torch.long), 10),  # no faces
        (torch.rand(1, 4, 3), torch.tensor([[0, 1, 7]]), 10),  # index out of range
        (torch.full((1, 3, 3), float("nan")), torch.tensor([[0, 1, 2]]), 10),
        (torch.zeros(1, 3, 3), torch.tensor([[0, 1, 2]]), 10),  # zero area
        (torch.rand(1, 3, 3), torch.tensor([[0, 1, 2]]), 0),
    ],
)
def test_bad_input_raises(verts, faces, n):
    with pytest.raises(InputError):
        sample_surface(verts, faces, n)


def test_alias_table_reproduces_the_distribution():
    for seed in range(8):
        g = torch.Generator().manual_seed(seed)
        F = int(torch.randint(2, 3000, (1,), generator=g))
        w = torch.rand(F, generator=g, dtype=torch.float64) ** 4 * 100  # heavy-tailed
        w[torch.rand(F, generator=g) < 0.2] = 0
        w[int(torch.randint(0, F, (1,), generator=g))] = 1e4  # one face dominates
        keep, alias = alias_table(w)
        assert ((keep >= 0) & (keep <= 1)).all()
        implied = keep.clone().index_add_(0, alias, 1 - keep) / F  # P(face) the table draws
        assert torch.allclose(implied, w / w.sum(), rtol=0, atol=1e-12)


def _frames_with_changing_ratios() -> tuple[torch.Tensor, torch.Tensor]:
    """Three frames of four triangles whose area ratios differ per frame (up to 10x)."""
    base = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    scales = torch.tensor([[1.0, 1.0, 1.0, 1.0], [3.0, 1.0, 0.3, 1.0], [0.5, 2.0, 2.0, 0.1]])  # (B, faces)
    verts = torch.stack(
        [torch.cat([base * s.sqrt() + torch.tensor([3.0 * k, 0, 0]) for k, s in enumerate(row)]) for row in scales]
    )
    return verts, torch.arange(12).reshape(4, 3)


@pytest.mark.parametrize("method, candidates", [("alias", None), ("alias", 7000), ("inverse_cdf", None)])
def test_each_frame_follows_its_own_areas(method, candidates):  # 7000: rows need top-up rounds
    verts, faces = _frames_with_changing_ratios()
    areas = face_areas(verts, faces)
    n = 60_000
    ids = draw_faces(areas, n, torch.Generator().manual_seed(4), method=method, candidates=candidates)
    assert ids.shape == (3, n)
    for b in range(3):
        counts = torch.bincount(ids[b], minlength=4).double()
        expected = n * areas[b].double() / areas[b].sum()
        chi2 = ((counts - expected) ** 2 / expected).sum().item()
        assert chi2 < 20.0, (b, counts, expected)  # 3 dof: P(chi2 > 20) < 2e-4


def test_points_come_in_random_order_and_frames_are_independent():
    # identical frames: a sampler that shared draws between frames, or returned faces in
    # sorted order, would show it here
    verts, faces = _uneven_mesh()
    verts = verts[:1].expand(2, -1, -1)
    ids = sample_surface_full(verts, faces, 20_000, torch.Generator().manual_seed(8)).face_ids.double()
    p = face_areas(verts, faces)[0].double()
    p = p / p.sum()
    same = (ids[0] == ids[1]).double().mean().item()
    assert abs(same - (p * p).sum().item()) < 0.02
    position = torch.arange(ids.shape[1], dtype=torch.float64)
    corr = torch.corrcoef(torch.stack([position, ids[0]]))[0, 1].item()
    assert abs(corr) < 0.05
