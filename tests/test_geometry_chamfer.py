"""Chamfer scores on hand-computed point sets; the fitting loss's value and gradient."""

import re

import numpy as np
import pytest
import torch

from h4d.errors import InputError
from h4d.geometry.chamfer import chamfer_loss, chamfer_scores
from h4d.geometry.knn import KDTrees


def test_chamfer_of_a_shifted_copy_and_of_an_extra_point():
    a = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    s = chamfer_scores(a + [0, 0, 0.1], a)  # every point 0.1 from its twin (nearest: the twin)
    assert s["accuracy"] == pytest.approx(0.1) and s["completeness"] == pytest.approx(0.1)
    assert s["chamfer_l1"] == pytest.approx(0.1) and s["chamfer_l2"] == pytest.approx(0.01)
    b = np.vstack([a, [[0, 0, 2.0]]])  # the prediction has one point 2 away from all of a
    s = chamfer_scores(b, a)
    assert s["accuracy"] == pytest.approx(2.0 / 4)  # pred -> gt: 0, 0, 0, 2
    assert s["completeness"] == pytest.approx(0.0)
    assert s["chamfer_l1"] == pytest.approx(0.25) and s["chamfer_l2"] == pytest.approx(0.5 * 4.0 / 4)


def test_chamfer_loss_value_gradient_and_directions():
    observed = np.array([[0.0, 0, 0], [1, 0, 0]])
    trees = KDTrees([observed])
    predicted = torch.tensor([[[0.0, 0.0, 0.2], [1.0, 0.0, 0.0], [5.0, 0.0, 0.0]]], requires_grad=True)
    both = chamfer_loss(predicted, trees, [0])
    # pred -> obs: 0.04, 0, 16 (mean 16.04 / 3); obs -> pred: 0.04, 0 (mean 0.02)
    assert both.item() == pytest.approx(16.04 / 3 + 0.02, rel=1e-6)
    both.sum().backward()
    # d/dz of point 0: pred->obs 2 * 0.2 / 3, obs->pred 2 * 0.2 / 2
    assert predicted.grad[0, 0, 2].item() == pytest.approx(0.4 / 3 + 0.2, rel=1e-5)
    one_way = chamfer_loss(predicted.detach(), trees, [0], predicted_to_observed=False)
    assert one_way.item() == pytest.approx(0.02, rel=1e-6)  # the far point costs nothing: partial input


def _brute_force_loss(predicted: np.ndarray, observed: np.ndarray, forward: bool, backward: bool) -> float:
    """Mean squared nearest-neighbour distance by an all-pairs numpy loop (no KD-tree)."""
    d2 = ((predicted[:, None, :] - observed[None, :, :]) ** 2).sum(-1)  # (N, M)
    return (d2.min(1).mean() if forward else 0.0) + (d2.min(0).mean() if backward else 0.0)


@pytest.mark.parametrize("forward, backward", [(True, True), (True, False), (False, True)])
def test_chamfer_loss_equals_a_brute_force_on_random_frames(forward, backward):
    rng = np.random.default_rng(7)
    clouds = [rng.normal(size=(m, 3)) * [0.3, 0.8, 0.2] for m in (40, 57, 33)]  # unequal sizes and spreads
    trees = KDTrees(clouds)
    frames = [2, 0]
    predicted = torch.tensor(rng.normal(size=(2, 25, 3)), dtype=torch.float64)
    loss = chamfer_loss(predicted, trees, frames, predicted_to_observed=forward, observed_to_predicted=backward)
    assert loss.shape == (2,) and loss.dtype == torch.float64
    expected = [_brute_force_loss(predicted[i].numpy(), clouds[f], forward, backward) for i, f in enumerate(frames)]
    np.testing.assert_allclose(loss.numpy(), expected, rtol=1e-6)


def test_chamfer_scores_equal_a_brute_force():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(31, 3)), rng.normal(size=(44, 3)) * [1.0, 0.5, 2.0]
    d = np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1))
    s = chamfer_scores(a, b)
    assert s["accuracy"] == pytest.approx(d.min(1).mean(), rel=1e-6)
    assert s["completeness"] == pytest.approx(d.min(0).mean(), rel=1e-6)
    assert s["chamfer_l1"] == pytest.approx(0.5 * (d.min(1).mean() + d.min(0).mean()), rel=1e-6)
    assert s["chamfer_l2"] == pytest.approx(0.5 * ((d.min(1) ** 2).mean() + (d.min(0) ** 2).mean()), rel=1e-6)


@pytest.mark.parametrize("shape", [(1, 5, 2), (2, 5, 3), (5, 3), (1, 5, 3, 1)])
def test_chamfer_loss_names_a_wrong_shape(shape):
    trees = KDTrees([np.zeros((4, 3))])
    with pytest.raises(InputError, match=r"predicted points must be \(1, N, 3\), got " + re.escape(str(shape))):
        chamfer_loss(torch.zeros(shape), trees, [0])


def test_chamfer_loss_needs_a_direction():
    trees = KDTrees([np.zeros((4, 3))])
    with pytest.raises(InputError, match="^chamfer_loss needs at least one direction$"):
        chamfer_loss(torch.zeros(1, 5, 3), trees, [0], predicted_to_observed=False, observed_to_predicted=False)


def test_chamfer_loss_keeps_the_prediction_dtype():
    """float32 predictions against clouds stored in float64 give a float32 loss (a float64 one
    would silently promote the whole fitting graph)."""
    trees = KDTrees([np.random.default_rng(0).normal(size=(20, 3))])
    loss = chamfer_loss(torch.zeros(1, 5, 3, dtype=torch.float32), trees, [0])
    assert loss.dtype == torch.float32
