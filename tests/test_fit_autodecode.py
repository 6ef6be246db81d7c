"""Auto-decoding on the toy model: it lowers the data term, it never looks at unobserved
frames, and partial input uses only the observed -> surface direction."""

import numpy as np
import pytest
import torch

from h4d.errors import InputError
from h4d.fit.autodecode import FitConfig, decode_frames, fit_codes, random_codes
from h4d.fit.observations import Observations


def _target(model, seed=1):
    g = torch.Generator().manual_seed(seed)
    codes = random_codes(model, 1, 0.5, g)
    with torch.no_grad():
        vertices, _ = decode_frames(model, codes, 2, list(range(model.config.num_frames)))
    return codes, vertices.numpy()


def test_fitting_lowers_the_data_term_and_approaches_the_target(toy_model):
    true_codes, vertices = _target(toy_model)
    obs = Observations.full(vertices)  # the decoded vertices as the observed points
    config = FitConfig(iterations=60, surface_points=256, clothed_frames=3, lr=3e-2)
    result = fit_codes(toy_model, obs, config, progress=False)
    data = [row["data"] for row in result.history]
    assert result.iterations == 60 and np.mean(data[-5:]) < 0.5 * np.mean(data[:5])
    with torch.no_grad():
        fitted, _ = decode_frames(toy_model, result.codes, 2, list(range(30)))
    start, _ = decode_frames(
        toy_model, random_codes(toy_model, 1, 0.01, torch.Generator().manual_seed(0)), 2, list(range(30))
    )
    from h4d.geometry.chamfer import chamfer_scores

    # the fitted surface is closer to the target than the initial one (Chamfer: the fit has no correspondences)
    after = np.mean([chamfer_scores(f, v)["chamfer_l1"] for f, v in zip(fitted.numpy(), vertices)])
    before = np.mean([chamfer_scores(f, v)["chamfer_l1"] for f, v in zip(start.detach().numpy(), vertices)])
    assert after < 0.8 * before  # (an untrained toy decoder cannot reach every target)


def test_unobserved_frames_are_never_looked_at(toy_model):
    _, vertices = _target(toy_model)
    observed = np.arange(30) % 3 == 0
    config = FitConfig(iterations=5, surface_points=128)
    a = fit_codes(toy_model, Observations(list(vertices), observed), config, progress=False)
    garbage = [v if o else v + 10.0 for v, o in zip(vertices, observed)]  # change only the hidden frames
    b = fit_codes(toy_model, Observations(garbage, observed), config, progress=False)
    for x, y in zip(a.codes.tensors(), b.codes.tensors()):
        torch.testing.assert_close(x, y)
    c = fit_codes(toy_model, Observations(list(vertices + 0.01), observed), config, progress=False)
    assert not torch.equal(a.codes.c_p, c.codes.c_p)  # the observed ones do matter


def test_partial_input_ignores_surface_far_from_the_data(toy_model):
    codes, vertices = _target(toy_model)
    half = [v[v[:, 2] > np.median(v[:, 2])] for v in vertices]  # one side of the body only
    # at the true codes: the partial data term (observed -> surface only) is near zero, the
    # two-way term is not (half of the surface lies far from the half cloud)
    at_truth = FitConfig(iterations=1, surface_points=2048, lr=1e-12, schedule=False, seed=0)
    data = {
        partial: fit_codes(
            toy_model, Observations(half, np.ones(30, bool), partial=partial), at_truth, init=codes, progress=False
        ).history[0]["data"]
        for partial in (True, False)
    }
    assert data[True] < 0.2 * data[False], data
    # and a fit from the truth drifts much less than the two-way fit, which pulls the
    # unobserved side onto the data (priors off: only the data term moves the codes)
    drift = {}
    for partial in (True, False):
        config = FitConfig(
            iterations=10, surface_points=512, lr=3e-3, seed=0, shape_prior_weight=0.0, pose_prior_weight=0.0
        )
        result = fit_codes(
            toy_model, Observations(half, np.ones(30, bool), partial=partial), config, init=codes, progress=False
        )
        with torch.no_grad():
            fitted, _ = decode_frames(toy_model, result.codes, 2, list(range(30)))
        drift[partial] = float(np.linalg.norm(fitted.numpy() - vertices, axis=-1).mean())
    assert drift[True] < 0.5 * drift[False], drift
    with pytest.raises(InputError, match="no frame is observed"):
        Observations(half, np.zeros(30, bool))
    with pytest.raises(InputError, match="frames"):
        fit_codes(toy_model, Observations(half[:10], np.ones(10, bool)), FitConfig(iterations=1), progress=False)


def test_early_stopping_and_coarse_pass(toy_model):
    _, vertices = _target(toy_model)
    obs = Observations.full(vertices)
    result = fit_codes(
        toy_model,
        obs,
        FitConfig(iterations=200, surface_points=128, patience=3, min_improvement=0.5, coarse_iterations=4),
        progress=False,
    )
    assert [row["stage"] for row in result.history[:4]] == [1] * 4
    assert result.iterations < 204  # stopped early: a 50 % improvement every 3 steps cannot last


def test_a_per_frame_translation_is_recovered(toy_model):
    codes, vertices = _target(toy_model)
    shift = np.zeros((30, 3))
    shift[:, 0] = np.linspace(0.0, 0.1, 30)  # a 10 cm drift over the window
    obs = Observations.full(vertices + shift[:, None])
    config = FitConfig(
        iterations=80,
        surface_points=512,
        lr=5e-3,
        schedule=False,
        fit_translation=True,
        seed=3,
        shape_prior_weight=0.0,
        pose_prior_weight=0.0,
    )  # the random target is far from the priors
    moved = fit_codes(toy_model, obs, config, init=codes, progress=False)
    fixed = fit_codes(
        toy_model, obs, FitConfig(**{**config.__dict__, "fit_translation": False}), init=codes, progress=False
    )
    assert fixed.translation is None and moved.translation.shape == (30, 3)
    # the drift is recovered up to a constant (the untrained toy decoder can also slide its
    # surface through the codes), and explains the data better than the codes alone
    found = moved.translation.numpy()
    assert np.abs((found - found.mean(0)) - (shift - shift.mean(0))).max() < 0.03
    assert np.mean([h["data"] for h in moved.history[-10:]]) < np.mean([h["data"] for h in fixed.history[-10:]])
