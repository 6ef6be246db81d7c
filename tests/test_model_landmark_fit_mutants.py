"""The landmark fit where its mutation run (docs/notes/mutation.md) found the first tests too
kind: each step against an independent computation — the shape solve against the optimality
of its own objective, the closed form against scipy's weighted Procrustes per part, the Adam
and code refinements against a loop written here, Levenberg–Marquardt against the optimum of
its cost — with non-uniform weights, several frames and noisy landmarks."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from h4d.body.joints import SMPL_PARENTS
from h4d.body.model import BodyModel
from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from h4d.data.landmarks import landmarks, surface_landmark_ids
from h4d.errors import InputError
from h4d.model.landmark_fit import (
    body_landmarks,
    closed_form_poses,
    fit_landmarks,
    fit_motion_codes,
    gauss_newton,
    part_members,
    solve_shape,
)


@pytest.fixture(scope="module")
def scene():
    """open-smpl in 4 frames of random poses and a random shape, the landmarks with 1 cm of noise,
    and non-uniform positive weights."""
    body = BodyModel.load("open-smpl")
    ids = surface_landmark_ids(body)
    g = torch.Generator().manual_seed(3)
    poses = torch.randn(4, 72, generator=g) * 0.3
    poses[:, :3] = torch.tensor([0.2, 1.9, -0.1])
    betas = torch.randn(1, 10, generator=g)
    transl = torch.randn(4, 3, generator=g) * 0.1
    out = body.forward_sequence(betas, poses[None])
    exact = landmarks(out.joints[0], out.vertices[0], ids) + transl[:, None]
    noisy = exact + torch.randn(exact.shape, generator=g) * 0.01
    weights = 0.2 + 1.8 * torch.rand(exact.shape[:2], generator=g)
    return body, ids, poses, betas[0], transl, exact, noisy, weights


def _objective(body, ids, betas, poses, transl, marks, weights, prior):
    """sum_f,l w |L(beta, pose_f) + t_f - m|^2 + prior * T * L * |beta|^2 (the solve's and the
    Levenberg-Marquardt's objective, written out)."""
    frames, count = marks.shape[:2]
    predicted = body_landmarks(body, betas, poses[None], ids)[0] + transl[:, None]
    return (weights * (predicted - marks).square().sum(-1)).sum() + prior * frames * count * betas.square().sum()


def test_the_shape_solve_is_the_optimum_of_its_weighted_objective(scene):
    body, ids, poses, _, _, _, noisy, weights = scene
    prior = 1e-3
    betas, transl = solve_shape(body, poses, noisy, ids, weights, prior)
    betas, transl = betas.clone().requires_grad_(True), transl.clone().requires_grad_(True)
    value = _objective(body, ids, betas, poses, transl, noisy, weights, prior)
    grad_b, grad_t = torch.autograd.grad(value, [betas, transl])
    # at a point off the optimum the gradient is large; at the solution it vanishes
    off_b, off_t = (betas.detach() + 0.05).requires_grad_(True), (transl.detach() + 0.01).requires_grad_(True)
    off = torch.autograd.grad(_objective(body, ids, off_b, poses, off_t, noisy, weights, prior), [off_b, off_t])
    assert float(grad_b.abs().max()) < 1e-3 * float(off[0].abs().max())
    assert float(grad_t.abs().max()) < 1e-3 * float(off[1].abs().max())
    assert float(betas.detach().abs().max()) > 0.1  # a real shape, not the prior's zero


def test_the_closed_form_is_each_parts_weighted_procrustes(scene):
    """Per part: the rotation taking its rest landmarks (about its joint) onto the observed ones,
    weighted — scipy's align_vectors — and SMPL's local rotations parent^T global."""
    body, ids, _, betas, _, _, noisy, weights = scene
    rest = landmarks(body.rest_joints(betas[None]), body.shaped(betas[None]), ids)[0]
    members = part_members(body, ids)
    local = closed_form_poses(rest, noisy, members, weights)
    for f in range(noisy.shape[0]):
        glob = []
        for joint, part in enumerate(members):
            others = part[1:]
            source = (rest[others] - rest[joint]).double().numpy()
            target = (noisy[f, others] - noisy[f, joint]).double().numpy()
            rotation, _ = Rotation.align_vectors(target, source, weights=weights[f, others].double().numpy())
            glob.append(rotation.as_matrix())
        for joint, parent in enumerate(SMPL_PARENTS):
            expected = glob[joint] if parent < 0 else glob[parent].T @ glob[joint]
            np.testing.assert_allclose(local[f, joint].double().numpy(), expected, atol=2e-5, err_msg=f"{f} {joint}")
    assert not torch.allclose(local, closed_form_poses(rest, noisy, members), atol=1e-4)  # the weights count


def test_zero_weight_landmarks_are_ignored_by_every_step(scene):
    body, ids, poses, betas, transl, exact, _, _ = scene
    spoiled = exact.clone()
    spoiled[:, [3, 40, 70]] += 0.3
    weights = torch.ones(exact.shape[:2])
    weights[:, [3, 40, 70]] = 0.0
    fit = fit_landmarks(body, spoiled, ids, weights=weights, shape_prior=0.0, lm_steps=6)
    angles = _angles_deg(fit.poses, poses)
    assert float(angles.max()) < 1.0, angles.max()
    assert float((fit.transl - transl).abs().max()) < 2e-4 and float((fit.betas - betas).abs().max()) < 0.03


def _angles_deg(a, b):
    ra, rb = axis_angle_to_matrix(a.reshape(-1, 24, 3)), axis_angle_to_matrix(b.reshape(-1, 24, 3))
    cos = ((ra.transpose(-1, -2) @ rb).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    return torch.rad2deg(torch.acos(cos.clamp(-1, 1)))


def test_weights_count_relative_to_their_own_frame(scene):
    """Each frame's weights are normalised by their own mean: scaling one frame's by 1000 and
    another's by 1e-3 leaves the fit as it was (a global normalisation would not, nor none).
    Without Levenberg-Marquardt: its accept/reject decisions amplify rounding differences
    (RESULTS.md, "Not stable to the last bit")."""
    body, ids, _, _, _, _, noisy, weights = scene
    scale = torch.tensor([1.0, 1e3, 1e-3, 7.0])[:, None]
    a = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=0, shape_prior=1e-4)
    b = fit_landmarks(body, noisy, ids, weights=weights * scale, lm_steps=0, shape_prior=1e-4)
    for name in ("betas", "poses", "transl"):
        torch.testing.assert_close(getattr(a, name), getattr(b, name), atol=2e-4, rtol=0, msg=name)


def test_the_fit_runs_the_levenberg_marquardt_steps_asked_for(scene):
    """lm_steps=1 is the closed-form start followed by exactly one gauss_newton step on the
    per-frame normalised weights, and it moves the answer."""
    body, ids, _, _, _, _, noisy, weights = scene
    start = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=0, shape_prior=1e-4)
    one = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=1, shape_prior=1e-4)
    w = weights / weights.mean(dim=1, keepdim=True)
    expected = gauss_newton(
        body, start.betas[None], start.poses, start.transl, noisy, ids, w, iterations=1, shape_prior=1e-4
    )
    for name, got, want in zip(("betas", "poses", "transl"), (one.betas[None], one.poses, one.transl), expected):
        torch.testing.assert_close(got, want, atol=1e-6, rtol=0, msg=name)
    assert float((one.poses - start.poses).abs().max()) > 1e-3


def test_the_closed_form_start_places_the_pelvis_and_alternates_shape_and_rotations(scene):
    """No Levenberg-Marquardt: after the last round's rotations the translation puts the
    shaped rest pelvis on the observed one; the shape is solved in every round but the last
    (one round: solved once), so one round and two differ."""
    body, ids, poses, _, _, exact, _, _ = scene
    fit = fit_landmarks(body, exact, ids, shape_prior=0.0, lm_steps=0)
    rest_pelvis = body.rest_joints(fit.betas[None])[0, 0]
    torch.testing.assert_close(fit.transl, exact[:, 0] - rest_pelvis, atol=1e-6, rtol=0)
    assert float(_angles_deg(fit.poses, poses).median()) < 10.0
    single = fit_landmarks(body, exact, ids, shape_prior=0.0, lm_steps=0, rounds=1)
    members, w = part_members(body, ids), torch.ones(exact.shape[:2])
    rest = body_landmarks(body, torch.zeros(1, 10), torch.zeros(1, 1, 72), ids)[0, 0]
    expected_poses = matrix_to_axis_angle(closed_form_poses(rest, exact, members, w)).reshape(4, 72)
    expected_betas, expected_transl = solve_shape(body, expected_poses, exact, ids, w, 0.0)
    torch.testing.assert_close(single.poses, expected_poses, atol=1e-6, rtol=0)
    torch.testing.assert_close(single.betas, expected_betas[0], atol=1e-5, rtol=0)
    torch.testing.assert_close(single.transl, expected_transl, atol=1e-6, rtol=0)
    twice = fit_landmarks(body, exact, ids, shape_prior=0.0, lm_steps=0, rounds=2)
    rest = body_landmarks(body, expected_betas, torch.zeros(1, 1, 72), ids)[0, 0]
    again = matrix_to_axis_angle(closed_form_poses(rest, exact, members, w)).reshape(4, 72)
    torch.testing.assert_close(twice.poses, again, atol=1e-6, rtol=0)
    torch.testing.assert_close(twice.betas, expected_betas[0], atol=1e-5, rtol=0)


@pytest.mark.parametrize("iterations", [1, 15])
def test_the_adam_refinement_is_the_weighted_loss_it_documents(scene, iterations):
    body, ids, _, _, _, _, noisy, weights = scene
    lr, prior = 0.01, 1e-3
    start = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=0, rounds=1, shape_prior=prior)
    got = fit_landmarks(
        body, noisy, ids, weights=weights, lm_steps=0, rounds=1, shape_prior=prior, iterations=iterations, lr=lr
    )
    w = weights / weights.mean(dim=1, keepdim=True)
    poses = start.poses.clone().requires_grad_(True)
    transl = start.transl.clone().requires_grad_(True)
    betas = start.betas[None].clone().requires_grad_(True)
    adam = torch.optim.Adam([poses, transl, betas], lr=lr)
    for _ in range(iterations):
        predicted = body_landmarks(body, betas, poses[None], ids)[0] + transl[:, None]
        loss = (w * (predicted - noisy).square().sum(-1)).mean() + prior * betas.square().sum()
        adam.zero_grad()
        loss.backward()
        adam.step()
    torch.testing.assert_close(got.poses, poses.detach(), atol=1e-6, rtol=0)
    torch.testing.assert_close(got.transl, transl.detach(), atol=1e-6, rtol=0)
    torch.testing.assert_close(got.betas, betas.detach()[0], atol=1e-6, rtol=0)
    assert float((got.poses - start.poses).abs().max()) > 1e-3  # it did move


def test_the_reported_error_is_each_frames_mean_landmark_distance_in_mm(scene):
    body, ids, _, _, _, _, noisy, weights = scene
    fit = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=3)
    predicted = body_landmarks(body, fit.betas[None], fit.poses[None], ids)[0] + fit.transl[:, None]
    expected = np.linalg.norm((predicted - noisy).double().numpy(), axis=-1).mean(axis=1) * 1000.0
    assert fit.error_mm.shape == (4,)
    np.testing.assert_allclose(fit.error_mm.double().numpy(), expected, rtol=1e-5)
    assert 5.0 < float(fit.error_mm.mean()) < 30.0  # the 1 cm noise, in millimetres


def test_levenberg_marquardt_reaches_the_optimum_of_its_cost(scene):
    """From the closed form on noisy, unequally weighted landmarks with a shape prior, the
    default 8 steps (what the encoder runs) end where the objective's gradient has all but
    vanished (in shape, every pose and translation) and at the objective of 25 steps. Measured:
    the gradient falls to 0.2 % (shape), 0.008 % (poses), 0.02 % (translations) of the start's;
    a finite-difference step of 1 rad or a starting damping of 1 leaves it at 6-12 %."""
    body, ids, _, _, _, _, noisy, weights = scene
    prior = 2e-3
    start = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=0, shape_prior=prior)
    first = (start.betas[None], start.poses, start.transl, noisy, ids, weights)
    betas, poses, transl = gauss_newton(body, *first, shape_prior=prior)
    long = gauss_newton(body, *first, iterations=25, shape_prior=prior)

    def gradients(b, p, t):
        b, p, t = (x.detach().clone().requires_grad_(True) for x in (b, p, t))
        value = _objective(body, ids, b, p, t, noisy, weights, prior)
        return torch.autograd.grad(value, [b, p, t])

    at = gradients(betas, poses, transl)
    before = gradients(start.betas[None], start.poses, start.transl)
    for name, g, g0, bound in zip(("betas", "poses", "transl"), at, before, (5e-3, 1e-3, 1e-3)):
        assert float(g.abs().max()) < bound * float(g0.abs().max()), name
    end = float(_objective(body, ids, betas, poses, transl, noisy, weights, prior))
    assert abs(end - float(_objective(body, ids, *long, noisy, weights, prior))) < 1e-4 * end
    assert end < 0.5 * float(_objective(body, ids, start.betas[None], start.poses, start.transl, noisy, weights, prior))


def test_the_fits_defaults_are_the_encoders(scene):
    """The encoder calls fit_landmarks with its own lm_steps and shape prior and relies on the
    rest of the defaults (two rounds; gauss_newton's damping and step, tested above): a call
    with them spelled out is the same fit, and another round count is not."""
    body, ids, _, _, _, _, noisy, weights = scene
    default = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=0, shape_prior=1e-4)
    spelled = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=0, shape_prior=1e-4, rounds=2, iterations=0)
    other = fit_landmarks(body, noisy, ids, weights=weights, lm_steps=0, shape_prior=1e-4, rounds=3)
    torch.testing.assert_close(default.poses, spelled.poses, atol=0, rtol=0)
    assert float((default.poses - other.poses).abs().max()) > 1e-4
    eight = fit_landmarks(body, noisy, ids, weights=weights, shape_prior=1e-4)
    explicit = fit_landmarks(body, noisy, ids, weights=weights, shape_prior=1e-4, lm_steps=8)
    nine = fit_landmarks(body, noisy, ids, weights=weights, shape_prior=1e-4, lm_steps=9)
    torch.testing.assert_close(eight.poses, explicit.poses, atol=0, rtol=0)
    assert float((eight.poses - nine.poses).abs().max()) > 1e-7


def test_fit_motion_codes_is_adam_on_the_weighted_landmark_loss(scene):
    """The code refinement against the loop it documents: Adam on (c_p, c_m) through the LMM's
    decode, the per-frame normalised weights, the prior on c_m."""
    from h4d.model.lmm import LinearMotionModel

    body, ids, poses, betas, transl, _, noisy, weights = scene
    g = torch.Generator().manual_seed(5)
    windows = (torch.randn(40, 30, 72, generator=g) * 0.2).cumsum(1) * 0.1
    lmm = LinearMotionModel.fit(windows, 30.0, body.fingerprint, whiten=True, root_relative=True)
    frames = 30
    marks = noisy[torch.arange(frames) % 4]
    w = weights[torch.arange(frames) % 4]
    shift = transl[torch.arange(frames) % 4]
    c_p0, c_m0 = torch.zeros(72), torch.zeros(lmm.code_dim)
    c_p0[:3] = poses[0, :3]
    lr, steps, prior = 0.03, 7, 1e-3
    # weights far below 1: only a per-frame normalisation (not a floor at 1) makes them relative
    got = fit_motion_codes(
        body, lmm, betas, shift, marks, ids, 0.01 * w, c_p0, c_m0, steps=steps, lr=lr, code_prior=prior
    )
    ww = w / w.mean(dim=1, keepdim=True)
    c_p, c_m = c_p0.clone()[None].requires_grad_(True), c_m0.clone()[None].requires_grad_(True)
    adam = torch.optim.Adam([c_p, c_m], lr=lr)
    for _ in range(steps):
        predicted = body_landmarks(body, betas[None], lmm.decode(c_p, c_m), ids)[0] + shift[:, None]
        loss = (ww * (predicted - marks).square().sum(-1)).mean() + prior * c_m.square().sum()
        adam.zero_grad()
        loss.backward()
        adam.step()
    torch.testing.assert_close(got[0], c_p.detach()[0], atol=1e-6, rtol=0)
    torch.testing.assert_close(got[1], c_m.detach()[0], atol=1e-6, rtol=0)
    assert float(got[1].abs().max()) > 1e-3 and got[0].shape == (72,) and got[1].shape == (lmm.code_dim,)
    assert not c_p0.requires_grad and float(c_m0.abs().max()) == 0.0  # the starting codes are not touched


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda m, w: (m[0], w), r"^landmarks must be \(T, 93, 3\), got \(93, 3\)$"),
        (lambda m, w: (m[..., :2], w), r"^landmarks must be \(T, 93, 3\), got \(4, 93, 2\)$"),
        (lambda m, w: (m[:, :92], w), r"^landmarks must be \(T, 93, 3\), got \(4, 92, 3\)$"),
        (lambda m, w: (m.index_put((torch.tensor([1]),), torch.tensor(float("inf"))), w), r"^landmarks contain NaN"),
        (lambda m, w: (m, w[:, :90]), r"^landmark weights must be finite, non-negative and \(4, 93\)$"),
        (lambda m, w: (m, w.index_put((torch.tensor([2]),), torch.tensor(float("nan")))), r"^landmark weights must"),
        (lambda m, w: (m, w.index_put((torch.tensor([2]),), torch.tensor(-0.5))), r"^landmark weights must"),
    ],
)
def test_each_bad_input_alone_is_named(scene, change, message):
    body, ids, _, _, _, exact, _, weights = scene
    marks, w = change(exact.clone(), weights.clone())
    with pytest.raises(InputError, match=message):
        fit_landmarks(body, marks, ids, weights=w)


def test_zero_weights_are_allowed(scene):
    body, ids, _, _, _, exact, _, weights = scene
    w = weights.clone()
    w[:, :5] = 0.0
    assert fit_landmarks(body, exact, ids, weights=w, lm_steps=1).poses.shape == (4, 72)


def test_a_start_shape_is_where_the_closed_form_begins(scene):
    """betas_init: with one round and no Levenberg-Marquardt, the closed form's rotations are
    taken at that shape, so the true shape as the start gives rotations nearer the truth."""
    body, ids, poses, betas, _, exact, _, _ = scene
    from_mean = fit_landmarks(body, exact, ids, shape_prior=0.0, lm_steps=0, rounds=1)
    from_truth = fit_landmarks(body, exact, ids, shape_prior=0.0, lm_steps=0, rounds=1, betas_init=betas)
    assert float(_angles_deg(from_truth.poses, poses).mean()) < float(_angles_deg(from_mean.poses, poses).mean())
    rest = landmarks(body.rest_joints(betas[None]), body.shaped(betas[None]), ids)[0]
    expected = closed_form_poses(rest, exact, part_members(body, ids))
    torch.testing.assert_close(from_truth.poses, matrix_to_axis_angle(expected).reshape(4, 72), atol=1e-5, rtol=0)
