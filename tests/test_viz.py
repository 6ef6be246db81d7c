import matplotlib.image as mpimg
import numpy as np
import pytest
import trimesh

from conftest import toy_pose_offsets
from h4d.data.dataset import Open4DDataset
from h4d.errors import InputError
from h4d.data.dataset import window_item, window_title
from h4d.viz.export import export_mesh, export_points
from h4d.viz.filmstrip import filmstrip
from h4d.viz.show import window_filmstrip


def test_filmstrip_draws_meshes_and_points(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    out = filmstrip(
        [[("mesh", sphere.vertices, sphere.faces)] * 2, [("points", sphere.vertices)] * 2],
        tmp_path / "f.png",
        row_titles=["mesh", "points"],
        col_titles=["a", "b"],
    )
    img = mpimg.imread(out)
    assert img.shape[0] == 400 and img.shape[1] == 400
    ink = (img[..., :3].mean(-1) < 0.95).mean()
    assert 0.1 < ink < 0.8  # something drawn, not everything
    # flat shading under a light from the upper front: the sphere's top is brighter than its bottom
    panel = img[:200, :200, :3].mean(-1)
    assert panel[60:80, 90:110].mean() > panel[140:160, 90:110].mean()


def test_a_large_mesh_fills_its_silhouette(tmp_path):
    """A 10k-vertex sphere (the render speed is benchmarks/bench_viz.py's job) covers the disc
    of its projected radius: no holes from dropped faces, nothing drawn outside it."""
    sphere = trimesh.creation.icosphere(subdivisions=5)  # 10k vertices, 20k faces
    out = filmstrip([[("mesh", sphere.vertices, sphere.faces)]], tmp_path / "s.png")
    img = mpimg.imread(out)[..., :3].mean(-1)
    ink = img < 0.95
    rows, cols = np.nonzero(ink)
    centre, radius = np.array([rows.mean(), cols.mean()]), (cols.max() - cols.min()) / 2
    yy, xx = np.mgrid[: img.shape[0], : img.shape[1]]
    inside = (yy - centre[0]) ** 2 + (xx - centre[1]) ** 2 < (0.9 * radius) ** 2
    assert ink[inside].mean() > 0.99
    assert abs(ink.sum() / (np.pi * radius**2) - 1.0) < 0.1


def test_show_window(tmp_path, toy_dataset, toy_body):
    root, _, _ = toy_dataset
    ds = Open4DDataset(root, "test", n_points=256, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    item = window_item(ds, 1)
    out = window_filmstrip(item, ds.body.faces.numpy(), tmp_path / "w.png", window_title(item, "test", 1), n_frames=4)
    img = mpimg.imread(out)
    assert img.shape[:2] == (600, 800)
    with pytest.raises(InputError, match="out of range"):
        window_item(ds, 99)


def test_export_roundtrip(tmp_path):
    box = trimesh.creation.box()
    for suffix in (".ply", ".obj"):
        path = export_mesh(tmp_path / f"m{suffix}", box.vertices, box.faces)
        back = trimesh.load(path, process=False)
        assert np.allclose(back.vertices, box.vertices) and len(back.faces) == 12
    pts = np.random.default_rng(0).normal(size=(100, 3))
    back = trimesh.load(export_points(tmp_path / "p.ply", pts))
    assert np.allclose(np.asarray(back.vertices), pts)
    with pytest.raises(InputError):
        export_mesh(tmp_path / "m.stl", box.vertices, box.faces)
    with pytest.raises(InputError):
        export_points(tmp_path / "p.ply", pts[:, :2])


def _ink(img: np.ndarray) -> float:
    return float((img[..., :3].mean(-1) < 0.95).mean())


def test_shared_view_keeps_relative_size(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2)
    small, large = sphere.vertices * 0.5, sphere.vertices
    row = [[("mesh", small, sphere.faces), ("mesh", large, sphere.faces)]]
    img = mpimg.imread(filmstrip(row, tmp_path / "s.png"))
    left, right = _ink(img[:, :200]), _ink(img[:, 200:])
    assert 0.15 < left / right < 0.35  # area ratio 1/4 under one view
    img = mpimg.imread(filmstrip(row, tmp_path / "z.png", shared_view=False))
    assert abs(_ink(img[:, :200]) - _ink(img[:, 200:])) < 0.02  # each panel zoomed on its content


def test_cloth_faces_are_coloured_apart_from_skin():
    from h4d.viz.render import CLOTH, SKIN
    from h4d.viz.show import cloth_colors

    faces = np.array([[0, 1, 2], [1, 2, 3], [3, 4, 5]])
    offsets = np.zeros((6, 3))
    offsets[:3, 2] = 0.01  # 1 cm of cloth on face 0's vertices; face 1 averages 6.7 mm
    colors = cloth_colors(offsets, faces)
    assert np.allclose(colors[0], CLOTH) and np.allclose(colors[1], CLOTH) and np.allclose(colors[2], SKIN)


def test_facing_yaw_turns_the_heading_to_the_camera():
    from h4d.viz.show import facing_yaw

    assert facing_yaw(np.zeros(3)) == pytest.approx(0.0, abs=1e-9)
    assert facing_yaw(np.array([0.0, np.pi / 2, 0.0])) == pytest.approx(-90.0)  # facing +X
    assert abs(facing_yaw(np.array([0.0, np.pi, 0.0]))) == pytest.approx(180.0)  # facing away
    # a forward lean (rotation about X) does not change the heading
    assert facing_yaw(np.array([0.4, 0.0, 0.0])) == pytest.approx(0.0, abs=1e-9)
