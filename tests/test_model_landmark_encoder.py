"""H4D with encoder.landmarks: shape and poses come from the landmark fit, the codes from the
LMM fit to the landmarks, and attach builds such a model from two checkpoints."""

import math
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
        assert torch.allclose(
            axis_angle_to_matrix(codes.c_p[b].reshape(24, 3)), axis_angle_to_matrix(c_p[0].reshape(24, 3)), atol=1e-4
        )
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
    lmm = LinearMotionModel.fit(
        poses, fps, fingerprint, threshold_rot=0.9, threshold_body=0.9, whiten=True, root_relative=True
    )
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
    fitted = fit_motion_codes(
        toy_body, lmm, item["betas"], transl, marks, ids, weights, c_p[0], c_m[0], steps=150, lr=0.05
    )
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
    config.encoder.motion_from_frames = True
    config.encoder.landmark_turn_fusion = "median"
    with pytest.raises(InputError, match="landmark_turn_fusion"):
        config.__post_init__()


@pytest.mark.parametrize("fusion", ["mean", "precision"])
def test_test_time_turns_combine_the_turned_back_answers(toy_dataset, toy_body, fusion):
    from h4d.body.rotations import yaw_matrices

    model = _model(toy_dataset, toy_body, landmark_turns=4, landmark_fit_steps=0, landmark_turn_fusion=fusion)
    points = torch.randn(1, 30, 64, 3) * 0.3
    with torch.no_grad():
        _, marks, weights = model.fit_frames(points)
        flat = points[0]
        answers, spreads = [], []
        for k in range(4):  # each turn by hand, in a loop over the frames' landmarks
            turn = yaw_matrices(torch.tensor([k * torch.pi / 2]))[0]
            votes = model.encoder.landmark_net(flat @ turn.T)
            answers.append(votes.landmarks @ turn)
            spreads.append(votes.spread)
        expected = torch.zeros_like(answers[0])
        for m in range(flat.shape[0]):
            for l in range(expected.shape[1]):
                share = [1.0 / (float(s[m, l]) ** 2 + 1e-4) if fusion == "precision" else 1.0 for s in spreads]
                expected[m, l] = sum(w * a[m, l] for w, a in zip(share, answers)) / sum(share)
        variance = sum(s**2 for s in spreads) / 4
    assert torch.allclose(marks[0], expected, atol=1e-5)
    assert torch.allclose(weights[0], 1 / (variance + 1e-4), rtol=1e-4)
    single = model.encoder.landmark_net(flat).landmarks
    assert not torch.allclose(marks[0], single, atol=1e-3)  # the turns do change the answer


def test_precision_fusion_trusts_the_turn_whose_votes_agree(toy_dataset, toy_body):
    """Two turns, one confident (spread 1 cm) and one not (20 cm), disagreeing on the height
    (y, which a turn about the vertical leaves alone): "precision" weighs them 1 / (1e-4 + 1e-4)
    against 1 / (0.04 + 1e-4), "mean" half each."""
    from h4d.model.landmark_net import LandmarkVotes

    class TwoAnswers(torch.nn.Module):  # the unturned frame (x > 0) is read confidently at y = +1
        def forward(self, points):
            m, n, _ = points.shape
            value, spread = (1.0, 0.01) if points[..., 0].mean() > 0 else (-1.0, 0.2)
            return LandmarkVotes(
                torch.full((m, 93, 3), value),
                torch.full((m, 93), spread),
                torch.zeros(m, n, 93, 3),
                torch.full((m, n, 93), 1 / n),
                torch.full((m, n, 93), -math.log(n)),
            )

    points = torch.zeros(1, 30, 8, 3)
    points[..., 0] = 0.5  # half a turn takes it to x = -0.5
    confident, unsure = 1 / 2e-4, 1 / 0.0401
    for fusion, expected in (("precision", (confident - unsure) / (confident + unsure)), ("mean", 0.0)):
        model = _model(toy_dataset, toy_body, landmark_turns=2, landmark_fit_steps=0, landmark_turn_fusion=fusion)
        model.encoder.landmark_net = TwoAnswers()
        with torch.no_grad():
            _, marks, _ = model.fit_frames(points)
        assert torch.allclose(marks[..., 1], torch.full_like(marks[..., 1], expected), atol=1e-5), fusion


@pytest.mark.parametrize("code_steps", [0, 5])
def test_a_reused_landmark_fit_gives_the_codes_of_a_new_one(toy_dataset, toy_body, code_steps):
    """What reconstruct's translation passes rely on: the landmark answer of an earlier call on
    the same points is reused exactly (shape, rotations, c_p, c_m), and the networks that read
    the centred points (c_a) still see the new centring."""
    model = _model(toy_dataset, toy_body, landmark_motion_residual=False, landmark_code_steps=code_steps)
    points = torch.randn(1, 30, 64, 3) * 0.3 + torch.tensor([0.0, 0.9, 0.0])
    with torch.no_grad():
        codes, found = model.encode_with_landmarks(points)
        again, found_again = model.encode_with_landmarks(points, found)
        shifted = points + torch.tensor([0.05, -0.02, 0.03])
        moved, _ = model.encode_with_landmarks(shifted, found)
    assert found is not None and found_again is not None
    for name in ("c_s", "c_p", "c_m", "c_a"):
        assert torch.equal(getattr(codes, name), getattr(again, name)), name
    for name in ("c_s", "c_p", "c_m"):
        assert torch.equal(getattr(codes, name), getattr(moved, name)), name
    assert not torch.allclose(codes.c_a, moved.c_a)  # c_a reads the points as centred now
    with pytest.raises(InputError, match="without encoder.landmarks"):
        H4D(H4DConfig.narrow(), toy_body, model.lmm).encode(points, found)


def test_one_sided_input_is_read_by_the_view_estimator(toy_dataset, toy_body):
    """encoder.view_landmarks: `one_sided` frames go through the second estimator, exactly as a
    model whose only estimator it is; whole clouds, and a model without one, ignore it."""
    plain = _model(toy_dataset, toy_body, landmark_motion_residual=False, landmark_code_steps=3)
    both = _model(
        toy_dataset,
        toy_body,
        landmark_motion_residual=False,
        landmark_code_steps=3,
        view_landmarks=True,
        view_landmark_point_widths=(8, 16),
        view_landmark_global_width=16,
        view_landmark_head_widths=(16, 8),
    )
    alone = _model(
        toy_dataset,
        toy_body,
        landmark_motion_residual=False,
        landmark_code_steps=3,
        landmark_point_widths=(8, 16),
        landmark_global_width=16,
        landmark_head_widths=(16, 8),
    )
    with torch.no_grad():  # every network's weights: the plain model's, the view one's its own
        for source, target in ((plain, both), (plain, alone)):
            weights = {k: v for k, v in source.state_dict().items() if not k.startswith("encoder.landmark_net.")}
            target.load_state_dict(weights, strict=False)
        for p in both.encoder.view_landmark_net.parameters():
            p.add_(0.05 * torch.randn_like(p))  # unlike anything the other model has
        alone.encoder.landmark_net.load_state_dict(both.encoder.view_landmark_net.state_dict())
    points = torch.randn(1, 30, 64, 3) * 0.3 + torch.tensor([0.0, 0.9, 0.0])
    with torch.no_grad():
        whole, one_sided = both.encode(points), both.encode(points, one_sided=True)
        for name, a, b in zip("spma", whole.tensors(), plain.encode(points).tensors()):
            assert torch.equal(a, b), name
        for name, a, b in zip("spma", one_sided.tensors(), alone.encode(points).tensors()):
            assert torch.equal(a, b), name
        assert (whole.c_s - one_sided.c_s).abs().max() > 1e-3  # the two estimators do differ here
        for name, a, b in zip("spma", plain.encode(points, one_sided=True).tensors(), plain.encode(points).tensors()):
            assert torch.equal(a, b), name
    assert sum(k.startswith("encoder.view_landmark_net.") for k in both.state_dict()) == len(
        list(both.encoder.view_landmark_net.state_dict())
    )
    config = H4DConfig.narrow()
    config.encoder.view_landmarks = True
    with pytest.raises(InputError, match="view_landmarks is a second landmark estimator"):
        config.__post_init__()


def test_pooled_estimators_are_one_precision_fusion(toy_dataset, toy_body):
    """fit_frames(nets=...): every estimator's turns enter one fusion — the default estimator
    passed alone changes nothing, and one estimator passed twice (every vote doubled) gives the
    same landmarks and weights."""
    model = _model(toy_dataset, toy_body, landmark_turns=2, landmark_fit_steps=0)
    points = torch.randn(1, 30, 64, 3) * 0.3
    net = model.encoder.landmark_net
    with torch.no_grad():
        _, marks, weights = model.fit_frames(points)
        _, alone, alone_w = model.fit_frames(points, nets=(net,))
        _, twice, twice_w = model.fit_frames(points, nets=(net, net))
    assert torch.equal(marks, alone) and torch.equal(weights, alone_w)
    torch.testing.assert_close(twice, marks, atol=1e-6, rtol=0)
    torch.testing.assert_close(twice_w, weights, atol=0, rtol=1e-5)
