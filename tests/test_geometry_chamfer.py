"""Chamfer scores on hand-computed point sets; the fitting loss's value and gradient."""

import numpy as np
import pytest
import torch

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
