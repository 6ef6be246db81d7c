"""A wider landmark estimator warm-started from a narrower one computes exactly its function."""

import pytest
import torch

from h4d.errors import InputError
from h4d.model.landmark_net import LandmarkNet, LandmarkNetConfig


def _trained_like(config: LandmarkNetConfig, seed: int = 0) -> LandmarkNet:
    torch.manual_seed(seed)
    net = LandmarkNet(config, num_landmarks=7)
    with torch.no_grad():  # a non-trivial output layer (the initial one is scaled down and bias-free)
        net.out.weight.normal_(0, 0.3)
        net.out.bias.normal_(0, 0.3)
    return net.eval()


@pytest.mark.parametrize("local_k", [0, 4])
def test_widened_net_computes_the_stored_function(local_k):
    small = LandmarkNetConfig(point_widths=(8, 16), global_width=12, head_widths=(16, 8), local_k=local_k)
    wide = LandmarkNetConfig(point_widths=(16, 24), global_width=32, head_widths=(40, 20), local_k=local_k)
    narrow = _trained_like(small)
    torch.manual_seed(1)
    wider = LandmarkNet(wide, num_landmarks=7)
    wider.load_state_dict(wider.widened_state(narrow.state_dict(), small))
    wider.eval()
    points = torch.randn(3, 50, 3) * 0.4
    a, b = narrow(points), wider(points)
    torch.testing.assert_close(b.landmarks, a.landmarks, atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(b.weights, a.weights, atol=1e-6, rtol=1e-5)
    # the new units are real: the widened layers hold fresh weights, not zeros
    assert wider.point_layers[0].weight[8:].abs().sum() > 0
    assert wider.head_layers[0].weight[16:].abs().sum() > 0
    # and they learn: a gradient step moves the output
    loss = wider(points).landmarks.square().sum()
    loss.backward()
    assert wider.out.weight.grad[:, 8:].abs().sum() > 0


def test_widening_refuses_other_layouts():
    small = LandmarkNetConfig(point_widths=(8, 16), global_width=12, head_widths=(16, 8))
    narrow = _trained_like(small)
    for other in (
        LandmarkNetConfig(point_widths=(8, 16, 16), global_width=12, head_widths=(16, 8)),  # deeper
        LandmarkNetConfig(point_widths=(4, 16), global_width=12, head_widths=(16, 8)),  # narrower
        LandmarkNetConfig(point_widths=(8, 16), global_width=12, head_widths=(16, 8), local_k=4),  # edge layer
    ):
        with pytest.raises(InputError, match="cannot widen"):
            LandmarkNet(other, 7).widened_state(narrow.state_dict(), small)
