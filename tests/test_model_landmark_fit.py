"""h4d.model.landmark_fit: exact landmarks give back the body (twist included); noisy ones a
body near it; bad input is refused."""

import pytest
import torch

from h4d.body.model import BodyModel
from h4d.body.rotations import axis_angle_to_matrix
from h4d.data.landmarks import landmarks, surface_landmark_ids
from h4d.errors import InputError
from h4d.model.landmark_fit import closed_form_poses, fit_landmarks, part_members, solve_shape


@pytest.fixture(scope="module")
def posed():
    """open-smpl in 6 frames of random poses (every joint twisted too) and a random shape."""
    body = BodyModel.load("open-smpl")
    ids = surface_landmark_ids(body)
    g = torch.Generator().manual_seed(0)
    poses = torch.randn(6, 72, generator=g) * 0.35
    poses[:, :3] = torch.tensor([0.3, 2.5, -0.2])  # turned round, leaning: not near the rest
    betas = torch.randn(1, 10, generator=g)
    transl = torch.randn(6, 3, generator=g) * 0.1
    out = body.forward_sequence(betas, poses[None])
    marks = landmarks(out.joints[0], out.vertices[0], ids) + transl[:, None]
    return body, ids, poses, betas[0], transl, marks, out.vertices[0] + transl[:, None]


def _angles_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    ra, rb = axis_angle_to_matrix(a.reshape(-1, 24, 3)), axis_angle_to_matrix(b.reshape(-1, 24, 3))
    cos = ((ra.transpose(-1, -2) @ rb).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    return torch.rad2deg(torch.acos(cos.clamp(-1, 1)))


def test_exact_landmarks_give_back_pose_twist_shape_and_translation(posed):
    body, ids, poses, betas, transl, marks, vertices = posed
    fit = fit_landmarks(body, marks, ids, shape_prior=0.0, lm_steps=12)
    angles = _angles_deg(fit.poses, poses)
    assert float(angles.max()) < 0.5, angles.max(0).values
    assert float((fit.betas - betas).abs().max()) < 0.02
    assert float((fit.transl - transl).abs().max()) < 1e-4
    fitted = body.forward_sequence(fit.betas[None], fit.poses[None]).vertices[0] + fit.transl[:, None]
    assert float((fitted - vertices).norm(dim=-1).max()) < 5e-4  # 0.5 mm anywhere on the body
    assert float(fit.error_mm.max()) < 0.1


def test_the_closed_form_alone_is_near_and_the_shape_solve_is_exact(posed):
    body, ids, poses, betas, transl, marks, _ = posed
    rest = landmarks(body.rest_joints(betas[None]), body.shaped(betas[None]), ids)[0]
    local = closed_form_poses(rest, marks, part_members(body, ids))
    angles = _angles_deg(_axis(local), poses)
    assert float(angles.median()) < 10.0  # skinning blends parts: close, not exact
    # with the true rotations the landmarks are linear in (shape, translation): solved exactly
    solved_betas, solved_transl = solve_shape(body, poses, marks, ids, torch.ones(6, marks.shape[1]), 0.0)
    assert float((solved_betas[0] - betas).abs().max()) < 1e-3
    assert float((solved_transl - transl).abs().max()) < 1e-5


def _axis(local: torch.Tensor) -> torch.Tensor:
    from h4d.body.rotations import matrix_to_axis_angle

    return matrix_to_axis_angle(local).reshape(local.shape[0], 72)


def test_noisy_landmarks_give_a_body_near_the_truth(posed):
    body, ids, _, _, _, marks, vertices = posed
    g = torch.Generator().manual_seed(1)
    noisy = marks + torch.randn(marks.shape, generator=g) * 0.01  # 1 cm per coordinate
    fit = fit_landmarks(body, noisy, ids)
    fitted = body.forward_sequence(fit.betas[None], fit.poses[None]).vertices[0] + fit.transl[:, None]
    error_mm = float((fitted - vertices).norm(dim=-1).mean()) * 1000
    assert error_mm < 15.0  # ~17 mm of 3D noise per landmark averages out over 93 landmarks
    # down-weighting a landmark moved far away keeps the fit on the others
    spoiled = marks.clone()
    spoiled[:, 30] += 0.5
    weights = torch.ones(marks.shape[:2])
    weights[:, 30] = 1e-6
    robust = fit_landmarks(body, spoiled, ids, weights=weights, shape_prior=0.0)
    fitted = body.forward_sequence(robust.betas[None], robust.poses[None]).vertices[0] + robust.transl[:, None]
    assert float((fitted - vertices).norm(dim=-1).mean()) < 2e-3


def test_bad_input_is_refused(posed):
    body, ids, _, _, _, marks, _ = posed
    with pytest.raises(InputError, match="landmarks must be"):
        fit_landmarks(body, marks[:, :50], ids)
    bad = marks.clone()
    bad[2, 5, 1] = float("nan")
    with pytest.raises(InputError, match="NaN"):
        fit_landmarks(body, bad, ids)
    with pytest.raises(InputError, match="weights"):
        fit_landmarks(body, marks, ids, weights=-torch.ones(marks.shape[:2]))
