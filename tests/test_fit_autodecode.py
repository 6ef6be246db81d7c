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


def _decoded_landmarks(model, codes):
    from h4d.data.landmarks import landmarks, surface_landmark_ids

    with torch.no_grad():
        decoded = model.decode(codes, stage=2, with_clothed=False)
    return landmarks(decoded.joints[0], decoded.vertices_naked[0], surface_landmark_ids(model.body))


def test_the_landmark_term_is_the_weighted_distance_about_each_frames_mean(toy_model):
    from h4d.data.landmarks import surface_landmark_ids
    from h4d.fit.autodecode import landmark_term

    ids = surface_landmark_ids(toy_model.body)

    codes, vertices = _target(toy_model)
    with torch.no_grad():
        decoded = toy_model.decode(codes, stage=2, with_clothed=False)
    joints, naked = decoded.joints[0], decoded.vertices_naked[0]
    marks = _decoded_landmarks(toy_model, codes).numpy()
    frames, count = marks.shape[:2]
    rng = np.random.default_rng(0)
    weights = rng.uniform(0.5, 2.0, (frames, count))
    # the body's own landmarks, each frame moved anywhere: nothing to pay
    moved = marks + rng.normal(size=(frames, 1, 3))
    obs = Observations(list(vertices), np.ones(frames, bool), landmarks=moved, landmark_weights=weights)
    assert float(landmark_term(ids, joints, naked, obs)) == pytest.approx(0.0, abs=1e-12)
    # one landmark 3 cm off in one frame: the term is that, computed by hand about the means
    shifted = moved.copy()
    shifted[4, 7] += [0.03, 0.0, 0.0]
    obs = Observations(list(vertices), np.ones(frames, bool), landmarks=shifted, landmark_weights=weights)
    error = (marks[4] - marks[4].mean(0)) - (shifted[4] - shifted[4].mean(0))
    w = weights[4] / weights[4].mean()
    expected = (w * (error**2).sum(-1)).sum() / (frames * count)
    assert float(landmark_term(ids, joints, naked, obs)) == pytest.approx(expected, rel=1e-4)  # float32 body
    # only observed frames count
    observed = np.ones(frames, bool)
    observed[4] = False
    obs = Observations(list(vertices), observed, landmarks=shifted, landmark_weights=weights)
    assert float(landmark_term(ids, joints, naked, obs)) == pytest.approx(0.0, abs=1e-12)


def test_a_fit_with_landmarks_is_pulled_to_them(toy_model):
    true_codes, vertices = _target(toy_model)
    other, _ = _target(toy_model, seed=5)
    marks = _decoded_landmarks(toy_model, other).numpy()  # landmarks of another body
    weights = np.ones(marks.shape[:2])
    config = FitConfig(iterations=40, surface_points=256, clothed_frames=3, lr=3e-2, schedule=False)
    plain = fit_codes(toy_model, Observations.full(vertices), config, progress=False)
    anchored_obs = Observations(list(vertices), np.ones(len(vertices), bool), landmarks=marks, landmark_weights=weights)
    anchored = fit_codes(
        toy_model, anchored_obs, FitConfig(**{**config.__dict__, "landmark_weight": 30.0}), progress=False
    )
    assert "landmarks" in anchored.history[0] and "landmarks" not in plain.history[0]
    distance = lambda codes: float(  # noqa: E731
        np.linalg.norm(
            (_decoded_landmarks(toy_model, codes).numpy() - marks)
            - (_decoded_landmarks(toy_model, codes).numpy() - marks).mean(1, keepdims=True),
            axis=-1,
        ).mean()
    )
    assert distance(anchored.codes) < 0.7 * distance(plain.codes)
    assert anchored.history[-1]["landmarks"] < 0.5 * anchored.history[0]["landmarks"]


def test_bad_landmarks_are_refused():
    points = [np.zeros((5, 3))] * 3
    with pytest.raises(InputError, match="come together"):
        Observations(points, np.ones(3, bool), landmarks=np.zeros((3, 4, 3)))
    with pytest.raises(InputError, match=r"\(3, L, 3\)"):
        Observations(points, np.ones(3, bool), landmarks=np.zeros((2, 4, 3)), landmark_weights=np.ones((2, 4)))
    with pytest.raises(InputError, match="do not match"):
        Observations(points, np.ones(3, bool), landmarks=np.zeros((3, 4, 3)), landmark_weights=np.ones((3, 5)))
    bad = np.zeros((3, 4, 3))
    bad[1, 2, 0] = np.nan
    with pytest.raises(InputError, match="finite"):
        Observations(points, np.ones(3, bool), landmarks=bad, landmark_weights=np.ones((3, 4)))
    with pytest.raises(InputError, match="positive"):
        Observations(points, np.ones(3, bool), landmarks=np.zeros((3, 4, 3)), landmark_weights=np.zeros((3, 4)))
    with pytest.raises(InputError):
        FitConfig(landmark_weight=-1.0)
