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


def test_neighbour_indices_are_the_k_nearest_other_points():
    import torch

    from h4d.geometry.knn import dense_neighbour_indices, neighbour_indices

    points = torch.randn(3, 60, 3)
    idx = neighbour_indices(points, 5)
    assert idx.shape == (3, 60, 5) and idx.dtype == torch.long
    dist = torch.cdist(points, points)
    dist.diagonal(dim1=1, dim2=2).fill_(float("inf"))  # not the point itself
    expected = dist.topk(5, largest=False).indices
    # the same sets of neighbours (ties in order aside)
    assert torch.equal(idx.sort(-1).values, expected.sort(-1).values)
    # the dense path (what a GPU runs) finds the same neighbours
    assert torch.equal(dense_neighbour_indices(points, 5).sort(-1).values, expected.sort(-1).values)
    assert neighbour_indices(points[:, :4], 10).shape == (3, 4, 3)  # capped at N - 1
    with pytest.raises(InputError, match="must be"):
        neighbour_indices(points[0], 3)
