import numpy as np
import pytest
import trimesh

from h4d.errors import InputError
from h4d.geometry.mesh_hierarchy import (
    MeshHierarchy,
    build_mesh_hierarchy,
    closest_point_on_triangles,
    scaled_laplacian,
)


def grid_mesh(n: int) -> tuple[np.ndarray, np.ndarray]:
    """An n x n planar grid in z = 0.3 x + 0.2 y, two triangles per cell."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    vertices = np.stack([u.ravel(), v.ravel(), 0.3 * u.ravel() + 0.2 * v.ravel()], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return vertices, faces


@pytest.fixture(scope="module")
def sphere_hierarchy(tmp_path_factory):
    mesh = trimesh.creation.icosphere(subdivisions=4)  # 2562 vertices
    cache = tmp_path_factory.mktemp("hierarchy")
    return build_mesh_hierarchy(mesh.vertices, mesh.faces, num_levels=4, cache_dir=cache), mesh, cache


def test_levels_halve_the_vertex_count(sphere_hierarchy):
    hierarchy, mesh, _ = sphere_hierarchy
    sizes = hierarchy.level_sizes
    assert sizes[0] == len(mesh.vertices)
    for fine, coarse in zip(sizes, sizes[1:]):
        assert 0.45 < coarse / fine < 0.55


def test_upsampling_rows_are_convex_weights(sphere_hierarchy):
    hierarchy, _, _ = sphere_hierarchy
    for i, up in enumerate(hierarchy.upsamplers):
        assert up.shape == (hierarchy.level_sizes[i], hierarchy.level_sizes[i + 1])
        np.testing.assert_allclose(np.asarray(up.sum(axis=1)).ravel(), 1.0, atol=1e-12)
        assert up.data.min() >= 0.0
        assert up.getnnz(axis=1).max() <= 3
        # fine vertices lie close to the coarse surface (mean edge length ~ 0.05-0.15 here)
        assert np.abs(up @ hierarchy.vertices[i + 1] - hierarchy.vertices[i]).max() < 0.02


def test_upsampling_reproduces_linear_functions_on_a_box():
    # Decimating a finely tessellated box keeps its flat faces, so every fine vertex lies on
    # the coarse surface and the barycentric map must reproduce linear functions exactly.
    box = trimesh.creation.box()
    for _ in range(4):
        box = box.subdivide()
    box.merge_vertices()
    hierarchy = build_mesh_hierarchy(box.vertices, box.faces, num_levels=3)
    assert hierarchy.level_sizes[2] < 0.3 * hierarchy.level_sizes[0]
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=3), rng.normal()
    for i, up in enumerate(hierarchy.upsamplers):
        f_coarse = hierarchy.vertices[i + 1] @ a + b
        f_fine = hierarchy.vertices[i] @ a + b
        np.testing.assert_allclose(up @ f_coarse, f_fine, atol=1e-9)


def test_closest_point_matches_dense_sampling():
    rng = np.random.default_rng(1)
    triangles = rng.normal(size=(50, 3, 3))
    points = rng.normal(size=(50, 3)) * 2
    closest, bary = closest_point_on_triangles(points, triangles)
    np.testing.assert_allclose(bary.sum(-1), 1.0, atol=1e-12)
    assert bary.min() >= 0
    # dense barycentric grid: nothing on the triangle is closer than the returned point
    s = np.linspace(0, 1, 120)
    uu, vv = np.meshgrid(s, s)
    keep = uu + vv <= 1
    grid = np.stack([1 - uu[keep] - vv[keep], uu[keep], vv[keep]], 1)  # (G, 3)
    samples = np.einsum("gk,tkc->tgc", grid, triangles)
    dense = np.sqrt(((samples - points[:, None]) ** 2).sum(-1)).min(1)
    ours = np.sqrt(((closest - points) ** 2).sum(-1))
    assert np.all(ours <= dense + 1e-9)
    assert np.all(dense - ours < 0.02 * np.linalg.norm(triangles[:, 1] - triangles[:, 0], axis=-1).max())


def test_scaled_laplacian_spectrum_and_definition():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    lap = scaled_laplacian(len(mesh.vertices), mesh.faces).toarray()
    assert np.allclose(lap, lap.T)
    eig = np.linalg.eigvalsh(lap)
    assert eig.min() == pytest.approx(-1.0, abs=1e-8)  # L has eigenvalue 0 on a connected mesh
    assert eig.max() == pytest.approx(1.0, abs=1e-5)
    # off-diagonal entries are -2/lmax / sqrt(d_i d_j) on edges, zero elsewhere
    edges = mesh.edges_unique
    degree = np.bincount(edges.ravel(), minlength=len(mesh.vertices))
    i, j = edges[0]
    lmax = 2.0 / (lap[i, i] + 1.0)  # diagonal is 2/lmax - 1
    assert lap[i, j] == pytest.approx(-2.0 / lmax / np.sqrt(degree[i] * degree[j]), rel=1e-9)


def test_cache_round_trip(sphere_hierarchy):
    hierarchy, mesh, cache = sphere_hierarchy
    files = list(cache.glob("mesh_hierarchy_*.npz"))
    assert len(files) == 1 and hierarchy.mesh_hash in files[0].name
    loaded = build_mesh_hierarchy(mesh.vertices, mesh.faces, num_levels=4, cache_dir=cache)
    assert loaded.level_sizes == hierarchy.level_sizes
    for a, b in zip(loaded.upsamplers + loaded.laplacians, hierarchy.upsamplers + hierarchy.laplacians):
        assert abs(a - b).max() < 1e-12
    dense = hierarchy.torch_upsamplers()[0].to_dense().numpy()
    np.testing.assert_allclose(dense, hierarchy.upsamplers[0].toarray(), atol=1e-6)


def test_bad_inputs_and_files(tmp_path, sphere_hierarchy):
    vertices, faces = grid_mesh(5)
    with pytest.raises(InputError, match="faces"):
        build_mesh_hierarchy(vertices, faces + 100)
    bad = vertices.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        build_mesh_hierarchy(bad, faces)
    with pytest.raises(InputError, match=r"\(V, 3\)"):
        build_mesh_hierarchy(vertices[:, :2], faces)
    hierarchy = sphere_hierarchy[0]
    path = tmp_path / "h.npz"
    hierarchy.save(path)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(InputError, match="truncated.npz"):
        MeshHierarchy.load(truncated)
    arrays = dict(np.load(path))
    del arrays["upsample_1_rows"]
    np.savez(tmp_path / "missing.npz", **arrays)
    with pytest.raises(InputError, match="missing key"):
        MeshHierarchy.load(tmp_path / "missing.npz")
