"""Where a depth camera's points average to on a surface (the translation estimate of a
one-sided view), against closed forms on a sphere."""

import re

import numpy as np
import pytest
import torch
import trimesh

from h4d.apps.translation import (
    cameras_surround,
    largest_camera_gaps,
    seen_surface_centroids,
    surface_centroids,
    viewpoint_array,
)
from h4d.errors import InputError

RADIUS = 0.2


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=RADIUS)
    centre = np.array([0.3, 1.1, -0.4])
    vertices = torch.as_tensor(mesh.vertices + centre)[None]
    return vertices, torch.as_tensor(mesh.faces), centre


def test_a_far_camera_sees_the_near_hemisphere_weighted_by_its_projected_area(sphere):
    vertices, faces, centre = sphere
    # pixels sample the surface with density cos(theta): over the near hemisphere the mean
    # height towards the camera is R * (1/3) / (1/2) = 2R/3 (the whole surface's centroid is 0)
    for direction in (np.array([0.0, 0.0, 1.0]), np.array([1.0, -2.0, 0.5]) / np.sqrt(5.25)):
        got = seen_surface_centroids(vertices, faces, (centre + 1000.0 * direction)[None, None]).numpy()[0]
        np.testing.assert_allclose(got - centre, 2 * RADIUS / 3 * direction, atol=2e-3 * RADIUS)


def test_a_near_camera_sees_less_than_a_hemisphere_and_weights_by_distance(sphere):
    vertices, faces, centre = sphere
    # at distance D from the centre the camera sees the cap cos(theta) > R/D, with density
    # cos(angle to the ray) / distance^2: integrated numerically on a fine grid of the cap
    distance = 0.5
    theta = np.linspace(0, np.arccos(RADIUS / distance), 20001)
    point_height = RADIUS * np.cos(theta)
    ray = np.sqrt(distance**2 + RADIUS**2 - 2 * distance * RADIUS * np.cos(theta))
    facing = (distance * np.cos(theta) - RADIUS) / ray
    weight = facing / ray**2 * np.sin(theta)
    expected = (weight * point_height).sum() / weight.sum()
    got = seen_surface_centroids(vertices, faces, (centre + [0.0, 0.0, distance])[None, None]).numpy()[0]
    np.testing.assert_allclose(got - centre, [0.0, 0.0, expected], atol=4e-3 * RADIUS)
    assert expected > 2 * RADIUS / 3  # nearer than the far camera's hemisphere


def test_cameras_on_both_sides_see_the_whole_centroid_and_none_falls_back(sphere):
    vertices, faces, centre = sphere
    whole = surface_centroids(vertices, faces).numpy()
    both = np.stack([centre + [0, 0, 500.0], centre - [0, 0, 500.0]])[None]
    np.testing.assert_allclose(seen_surface_centroids(vertices, faces, both).numpy(), whole, atol=1e-3 * RADIUS)
    # a camera inside sees only back faces: no weight anywhere, the whole surface's centroid
    inside = centre[None, None]
    np.testing.assert_allclose(seen_surface_centroids(vertices, faces, inside).numpy(), whole, atol=1e-12)


def test_every_frame_has_its_own_cameras(sphere):
    vertices, faces, centre = sphere
    two = torch.cat([vertices, vertices + torch.tensor([2.0, 0.0, 0.0], dtype=vertices.dtype)])
    views = np.stack([centre + [0, 0, 1000.0], centre + [2.0, 1000.0, 0.0]])[:, None]
    got = seen_surface_centroids(two, faces, views).numpy()
    np.testing.assert_allclose(got[0] - centre, [0, 0, 2 * RADIUS / 3], atol=2e-3 * RADIUS)
    np.testing.assert_allclose(got[1] - centre, [2.0, 2 * RADIUS / 3, 0], atol=2e-3 * RADIUS)


def test_viewpoints_of_the_wrong_shape_are_refused(sphere):
    vertices, faces, _ = sphere
    for bad in (np.zeros((1, 3)), np.zeros((2, 1, 3)), np.zeros((1, 1, 2))):
        with pytest.raises(InputError, match=r"viewpoints must be \(1, cameras, 3\)"):
            seen_surface_centroids(vertices, faces, bad)


def test_frames_without_cameras_take_the_nearest_frame_s():
    """Frames no camera recorded (a gap in a depth folder's numbering, frames to predict) take
    the cameras of the nearest frame that has them, as the points of a missing frame do."""
    a, b, c = (np.full((2, 3), v, float) for v in (1.0, 2.0, 3.0))
    filled = viewpoint_array([a, None, None, b, None, c, None], 7)
    np.testing.assert_array_equal(filled[:, 0, 0], [1, 1, 2, 2, 2, 3, 3])  # frame 4, as near to both: the earlier
    assert filled.shape == (7, 2, 3) and filled.dtype == np.float64
    with pytest.raises(InputError, match="no frame has a camera"):
        viewpoint_array([None, None], 2)
    with pytest.raises(InputError, match=re.escape("viewpoints must be (3, cameras, 3), got (2, 2, 3)")):
        viewpoint_array([a, b], 3)


def test_camera_gaps_and_surrounding_rigs():
    """The widest heading gap between cameras about the vertical through the person, from rigs
    whose answer is known: headings 10, 100, 240 deg -> gaps 90, 140, 130; the heights and
    distances of the cameras and the person's place do not matter, the order of the cameras
    neither; a rig surrounds the person when its median frame's widest gap is at most 150 deg."""
    centres = np.array([[0.3, 1.0, -0.2], [5.0, 0.9, 4.0]])

    def rig(degrees, distances, heights):
        a = np.radians(degrees)
        ring = np.stack([distances * np.sin(a), heights, distances * np.cos(a)], axis=-1)
        return np.stack([c + ring for c in centres])

    three = rig(np.array([240.0, 10.0, 100.0]), np.array([2.0, 3.5, 1.2]), np.array([0.5, 2.0, -0.4]))
    np.testing.assert_allclose(largest_camera_gaps(centres, three), [140.0, 140.0], atol=1e-9)
    assert cameras_surround(centres, three)
    assert not cameras_surround(centres, three, max_gap_deg=139.0)
    opposite = rig(np.array([30.0, 210.0]), np.array([2.5, 3.0]), np.array([1.0, 1.0]))
    assert not cameras_surround(centres, opposite)
    # a heading that wraps past 180 deg: 170 and -170 are 20 deg apart, the gap is the other side
    wrap = rig(np.array([170.0, -170.0]), np.array([2.0, 2.0]), np.array([1.0, 1.0]))
    np.testing.assert_allclose(largest_camera_gaps(centres, wrap), [340.0, 340.0], atol=1e-9)
    one = rig(np.array([33.0]), np.array([2.5]), np.array([1.5]))
    np.testing.assert_allclose(largest_camera_gaps(centres, one), [360.0, 360.0])
    four = rig(np.array([5.0, 95.0, 185.0, 275.0]), np.full(4, 2.5), np.full(4, 1.5))
    np.testing.assert_allclose(largest_camera_gaps(centres, four), [90.0, 90.0], atol=1e-9)
    assert cameras_surround(centres, four) and not cameras_surround(centres, one)
    # the median frame decides: one frame of three with a camera moved behind its neighbour
    frames = np.concatenate([four, four[:1]])
    frames[2, 1] = frames[2, 0]
    assert cameras_surround(np.concatenate([centres, centres[:1]]), frames)
