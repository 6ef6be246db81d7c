"""H4D with encoder.landmarks: shape and poses come from the landmark fit, the codes from the
LMM fit to the landmarks, and attach builds such a model from two checkpoints."""

import pytest
import torch

from h4d.body.rotations import axis_angle_to_matrix, canonical_window
from h4d.data.store import training_pose_windows
from h4d.errors import InputError
from h4d.model.config import H4DConfig
from h4d.model.h4d import H4D
from h4d.model.landmark_fit import body_landmarks
from h4d.model.lmm import LinearMotionModel


def _model(toy_dataset, toy_body, **encoder):
    root, _, _ = toy_dataset
    poses, fps, fingerprint = training_pose_windows(root)
    config = H4DConfig.narrow()
    config.encoder.frame_pose_head = config.encoder.motion_from_frames = True
    config.encoder.landmarks = True
    config.encoder.landmark_point_widths, config.encoder.landmark_global_width = (16, 32), 32
    config.encoder.landmark_head_widths = (32, 16)
    for key, value in encoder.items():
        setattr(config.encoder, key, value)
    config.__post_init__()
    torch.manual_seed(0)
    return H4D(config, toy_body, LinearMotionModel.fit(poses, fps, fingerprint, whiten=True, root_relative=True)).eval()


def test_codes_come_from_the_landmark_fit(toy_dataset, toy_body):
    model = _model(toy_dataset, toy_body, landmark_motion_residual=False)
    assert model.encoder.shape_encoder is None and model.encoder.pose_encoder is None
    points = torch.randn(2, 30, 64, 3) * 0.3 + torch.tensor([0.0, 0.9, 0.0])
    with torch.no_grad():
        fits, marks, weights = model.fit_frames(points)
        codes = model.encode(points)
    assert marks.shape == (2, 30, 24 + len(model.landmark_vertex_ids), 3) and weights.shape == marks.shape[:3]
    for b in range(2):
        assert torch.allclose(codes.c_s[b], fits[b].betas)
        c_p, c_m = model.lmm.project(canonical_window(fits[b].poses[None]))
        assert torch.allclose(axis_angle_to_matrix(codes.c_p[b].reshape(24, 3)),
                              axis_angle_to_matrix(c_p[0].reshape(24, 3)), atol=1e-4)
        assert torch.allclose(codes.c_m[b], c_m[0], atol=1e-4)  # the projection alone, no GRU residual


def test_fitting_the_codes_brings_the_lmm_body_to_the_landmarks(toy_dataset, toy_body):
    """A window the LMM cannot represent exactly (few components): the fitted codes' body
    is much nearer the window's landmarks than the projection of its poses."""
    from conftest import toy_pose_offsets
    from h4d.data.dataset import Open4DDataset
    from h4d.data.landmarks import landmarks, surface_landmark_ids
    from h4d.model.landmark_fit import fit_motion_codes

    root, _, _ = toy_dataset
    poses, fps, fingerprint = training_pose_windows(root)
    lmm = LinearMotionModel.fit(poses, fps, fingerprint, threshold_rot=0.9, threshold_body=0.9, whiten=True,
                                root_relative=True)
    item = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)[0]
    ids = surface_landmark_ids(toy_body)
    marks = landmarks(item["keypoints"][:, :24], item["vertices_naked"], ids)
    weights = torch.ones(marks.shape[:2])
    c_p, c_m = lmm.project(canonical_window(item["poses"][None]))
    transl = torch.zeros(30, 3)

    def error(c_p, c_m):
        body = body_landmarks(toy_body, item["betas"][None], lmm.decode(c_p.reshape(1, -1), c_m.reshape(1, -1)), ids)
        return float((body[0] - marks).norm(dim=-1).mean())

    before = error(c_p, c_m)
    fitted = fit_motion_codes(toy_body, lmm, item["betas"], transl, marks, ids, weights, c_p[0], c_m[0], steps=150, lr=0.05)
    assert before > 0.01  # the projection is lossy (> 1 cm): the test is not vacuous
    assert error(*fitted) < 0.7 * before


def test_landmarks_need_the_pieces_they_replace():
    config = H4DConfig.narrow()
    config.encoder.landmarks = True
    with pytest.raises(InputError, match="frame_pose_head"):
        config.__post_init__()
    config.encoder.frame_pose_head = True
    config.encoder.landmark_code_steps = 5
    with pytest.raises(InputError, match="landmark_code_steps"):
        config.__post_init__()


def test_test_time_turns_average_the_turned_back_answers(toy_dataset, toy_body):
    from h4d.body.rotations import yaw_matrices

    model = _model(toy_dataset, toy_body, landmark_turns=4, landmark_fit_steps=0)
    points = torch.randn(1, 30, 64, 3) * 0.3
    with torch.no_grad():
        _, marks, weights = model.fit_frames(points)
        flat = points[0]
        expected, variance = 0.0, 0.0
        for k in range(4):
            turn = yaw_matrices(torch.tensor([k * torch.pi / 2]))[0]
            votes = model.encoder.landmark_net(flat @ turn.T)
            expected = expected + votes.landmarks @ turn / 4
            variance = variance + votes.spread ** 2 / 4
    assert torch.allclose(marks[0], expected, atol=1e-5)
    assert torch.allclose(weights[0], 1 / (variance + 1e-4), rtol=1e-4)
    single = model.encoder.landmark_net(flat).landmarks
    assert not torch.allclose(marks[0], single, atol=1e-3)  # the turns do change the answer
