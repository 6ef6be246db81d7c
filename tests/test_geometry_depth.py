"""Depth by ray casting: a plane at a known distance, a sphere's visible half, and
back-projection that lands on the surface."""

import numpy as np
import pytest
import trimesh

from h4d.errors import InputError
from h4d.geometry.depth import Camera, back_project, orbit_cameras, render_depth


def test_a_wall_facing_the_camera_has_constant_depth():
    wall = trimesh.creation.box(extents=(20, 20, 0.01))
    camera = Camera.look_at((0, 0, 3.005), (0, 0, 0), width=64, height=48)
    depth = render_depth(wall.vertices, wall.faces, camera)
    assert depth.shape == (48, 64)
    np.testing.assert_allclose(depth, 3.0, atol=1e-6)  # z-depth, not ray length, even at the corners
    points = back_project(depth, camera)
    np.testing.assert_allclose(points[:, 2], 0.005, atol=1e-6)


def test_sphere_points_lie_on_the_visible_half():
    sphere = trimesh.creation.icosphere(subdivisions=5)
    camera = Camera.look_at((0, 0, 4.0), (0, 0, 0), fov_deg=40, width=96, height=96)
    depth = render_depth(sphere.vertices, sphere.faces, camera)
    points = back_project(depth, camera)
    assert 0 < len(points) < 96 * 96
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 1.0, atol=2e-3)
    assert (points[:, 2] > -0.05).all()  # nothing from the far side
    assert depth[48, 48] == pytest.approx(3.0, abs=2e-3) and depth[0, 0] == 0


def test_orbit_turns_once_around_the_body():
    v = np.random.default_rng(0).normal(size=(30, 100, 3)) * [0.2, 0.8, 0.2] + [1.0, 1.0, -2.0]
    cams = orbit_cameras(v)
    offsets = np.array([c.position for c in cams]) - np.array(
        [[(f.min(0)[0] + f.max(0)[0]) / 2, 0, (f.min(0)[2] + f.max(0)[2]) / 2] for f in v]
    )
    assert np.allclose(np.hypot(offsets[:, 0], offsets[:, 2]), 2.5)
    angles = np.unwrap(np.arctan2(offsets[:, 0], offsets[:, 2]))
    assert angles[-1] - angles[0] == pytest.approx(2 * np.pi * 29 / 30)
    with pytest.raises(InputError):
        Camera.look_at((0, 0, 0), (0, 0, 0))
    with pytest.raises(InputError, match="finite"):
        Camera((0, float("nan"), 0), np.eye(3))
    again = Camera.from_dict(cams[3].to_dict())
    np.testing.assert_allclose(again.rotation, cams[3].rotation)


def test_a_depth_folder_reads_back_and_an_empty_image_is_missing_only_when_allowed(tmp_path):
    import json

    from h4d.cli.apps import _placed
    from h4d.data.user_frames import load_depth_frames

    sphere = trimesh.creation.icosphere(subdivisions=4)
    camera = Camera.look_at((0, 0, 4.0), (0, 0, 0), fov_deg=40, width=64, height=64)
    depth = render_depth(sphere.vertices, sphere.faces, camera)
    (tmp_path / "cameras.json").write_text(json.dumps(camera.to_dict()))
    for index in (0, 1, 4):  # frames 2 and 3 were never written
        np.save(tmp_path / f"depth_{index:04d}.npy", depth.astype(np.float32))
    np.save(tmp_path / "depth_0005.npy", np.zeros_like(depth))  # nothing measured
    with pytest.raises(InputError, match="depth_0005.npy.*no valid pixel|no valid pixel.*depth_0005.npy"):
        load_depth_frames(tmp_path)
    frames, names = load_depth_frames(tmp_path, missing_ok=True)
    assert names == ["depth_0000.npy", "depth_0001.npy", "depth_0004.npy", "depth_0005.npy"]
    assert frames[3] is None
    np.testing.assert_allclose(np.linalg.norm(frames[0], axis=1), 1.0, atol=3e-3)  # on the sphere, in metres
    sequence = _placed(frames, names, 8)
    assert [f is not None for f in sequence] == [True, True, False, False, True, False, False, False]
    for name in names:
        np.save(tmp_path / name, np.zeros_like(depth))
    with pytest.raises(InputError, match="no depth image has a valid pixel"):
        load_depth_frames(tmp_path, missing_ok=True)


def test_project_inverts_back_project():
    """Every measured pixel's back-projected point projects onto that pixel's centre at its
    depth; a point behind the camera or beside the image is not in it."""
    camera = Camera.look_at((0.4, 1.2, 2.5), (0.0, 0.9, 0.0), fov_deg=55, width=40, height=30)
    rng = np.random.default_rng(3)
    depth = rng.uniform(1.0, 4.0, (30, 40))
    depth[rng.random((30, 40)) < 0.2] = 0.0
    points = back_project(depth, camera)
    u, v, z = camera.project(points)
    rows, cols = np.nonzero(depth > 0)
    np.testing.assert_allclose(u, cols + 0.5, atol=1e-6)
    np.testing.assert_allclose(v, rows + 0.5, atol=1e-6)
    np.testing.assert_allclose(z, depth[rows, cols], atol=1e-9)
    inside, _ = camera.in_image(points)
    assert inside.all()
    behind = 2 * camera.position - points[:1]  # mirrored through the camera
    beside = camera.position + 3.0 * camera.rotation[:, 0] - 1.0 * camera.rotation[:, 2]  # 3 m right, 1 m ahead
    assert not camera.in_image(np.concatenate([behind, beside[None]]))[0].any()
