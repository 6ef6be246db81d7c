"""h4d.geometry.visibility: hidden point removal against scenes whose visible set is known."""

import numpy as np
import pytest

from h4d.errors import InputError
from h4d.geometry.visibility import visible_points


def _sphere(n: int, seed: int = 0) -> np.ndarray:
    p = np.random.default_rng(seed).normal(size=(n, 3))
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def test_a_sphere_shows_the_cap_its_tangent_cone_touches():
    points = _sphere(4000)
    viewpoint = np.array([0.0, 0.0, 4.0])
    truth = points[:, 2] > 1.0 / 4.0  # a unit sphere seen from distance d shows z > 1/d
    seen = visible_points(points, viewpoint)
    precision, recall = (seen & truth).sum() / seen.sum(), (seen & truth).sum() / truth.sum()
    assert precision > 0.93 and recall > 0.98, (precision, recall)
    assert points[seen, 2].min() > 0.15  # what it adds lies just past the horizon, never beyond
    # the same from another side: it is the viewpoint that decides
    other = visible_points(points, np.array([-4.0, 0.0, 0.0]))
    assert points[other, 0].max() < -0.15 and other.sum() > 0.98 * (points[:, 0] < -0.25).sum()


def test_a_plate_hides_what_lies_behind_it():
    rng = np.random.default_rng(1)
    back = np.c_[rng.uniform(-1, 1, (3000, 2)), np.zeros(3000)]
    front = np.c_[rng.uniform(-0.2, 0.2, (400, 2)), np.full(400, 0.5)]
    points = np.vstack([back, front])
    seen = visible_points(points, np.array([0.0, 0.0, 3.0]))
    assert seen[3000:].mean() > 0.9  # the plate itself
    # from z = 3 the plate's shadow on z = 0 is |x|, |y| < 0.2 * 3 / 2.5 = 0.24
    shadow = (np.abs(back[:, :2]) < 0.2).all(axis=1)
    clear = (np.abs(back[:, :2]) > 0.35).any(axis=1)
    assert seen[:3000][shadow].mean() < 0.05
    assert seen[:3000][clear].mean() > 0.85


def test_degenerate_and_bad_clouds():
    assert visible_points(np.zeros((3, 3)) + [1, 2, 3], np.zeros(3)).all()  # too few for a hull: all seen
    flat = np.c_[np.random.default_rng(2).uniform(size=(50, 2)), np.zeros(50)]
    assert visible_points(flat, np.array([0.5, 0.5, 0.0])).all()  # the viewpoint in their plane
    with pytest.raises(InputError, match="finite points"):
        visible_points(np.zeros((10, 2)), np.zeros(3))
    with pytest.raises(InputError, match="finite points"):
        visible_points(np.full((10, 3), np.nan), np.zeros(3))
