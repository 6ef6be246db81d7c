"""KD-tree nearest neighbours against brute force, and their input checks."""

import numpy as np
import pytest

from h4d.errors import InputError
from h4d.geometry.knn import KDTrees, nearest


def test_nearest_matches_brute_force():
    rng = np.random.default_rng(0)
    query, reference = rng.normal(size=(300, 3)), rng.normal(size=(500, 3))
    dist, idx = nearest(query, reference)
    dense = np.linalg.norm(query[:, None] - reference[None], axis=-1)
    np.testing.assert_array_equal(idx, dense.argmin(1))
    np.testing.assert_allclose(dist, dense.min(1), rtol=1e-5)


def test_trees_per_frame_answer_their_own_frame():
    rng = np.random.default_rng(1)
    frames = [rng.normal(size=(n, 3)) for n in (50, 80)]  # frames may differ in size
    trees = KDTrees(frames)
    for t, frame in enumerate(frames):
        dist, idx = trees.query(t, frame[::3] + 1e-9)
        np.testing.assert_array_equal(idx, np.arange(len(frame))[::3])
        assert dist.max() < 1e-6


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((4, 2)), np.full((3, 3), np.nan)])
def test_bad_points_are_refused(bad):
    with pytest.raises(InputError):
        nearest(bad, np.zeros((3, 3)))
