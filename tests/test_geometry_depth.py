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
    again = Camera.from_dict(cams[3].to_dict())
    np.testing.assert_allclose(again.rotation, cams[3].rotation)
