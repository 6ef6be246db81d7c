"""Winding-number inside tests: a sphere, and two overlapping boxes (where parity fails)."""

import numpy as np
import trimesh

from h4d.geometry.inside import inside_mesh, winding_numbers


def test_points_in_and_out_of_a_sphere():
    sphere = trimesh.creation.icosphere(subdivisions=4)
    rng = np.random.default_rng(0)
    queries = rng.uniform(-1.2, 1.2, size=(5000, 3))
    radius = np.linalg.norm(queries, axis=1)
    clear = np.abs(radius - 1) > 0.02  # away from the faceted surface
    inside = inside_mesh(sphere.vertices, sphere.faces, queries)
    assert (inside[clear] == (radius[clear] < 1)).all()


def test_overlapping_parts_count_as_inside():
    a = trimesh.creation.box(extents=(2, 2, 2))
    b = trimesh.creation.box(extents=(2, 2, 2))
    b.apply_translation((1.0, 0, 0))
    union = trimesh.util.concatenate([a, b])  # self-intersecting, like an arm through a torso
    queries = np.array([[0.5, 0, 0], [-0.5, 0, 0], [1.8, 0, 0], [3.0, 0, 0]])
    w = winding_numbers(union.vertices, union.faces, queries)
    np.testing.assert_allclose(w, [2, 1, 1, 0], atol=1e-3)
    assert inside_mesh(union.vertices, union.faces, queries).tolist() == [True, True, True, False]
