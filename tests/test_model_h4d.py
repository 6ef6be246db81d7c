import pytest
import torch

from h4d.errors import InputError
from h4d.model.config import H4DConfig
from h4d.model.h4d import H4D, Codes
from h4d.model.lmm import LinearMotionModel
from h4d.model.losses import Targets, h4d_loss
from test_lmm import motion_windows
from test_model_synthetic_body import synthetic_body


@pytest.fixture(scope="module")
def body():
    return synthetic_body(2)  # 162 vertices: hierarchy 162, 81, 41, 21


@pytest.fixture(scope="module")
def lmm(body):
    return LinearMotionModel.fit(motion_windows(120), 30.0, body.fingerprint)


def make_model(body, lmm, **overrides) -> H4D:
    torch.manual_seed(0)
    return H4D(H4DConfig.narrow(**overrides), body, lmm)


@pytest.fixture(scope="module")
def model(body, lmm):
    return make_model(body, lmm)


def random_codes(model: H4D, batch: int = 2, seed: int = 0) -> Codes:
    g = torch.Generator().manual_seed(seed)
    return Codes(
        c_s=torch.randn(batch, 10, generator=g),
        c_p=0.3 * torch.randn(batch, 72, generator=g),
        c_m=torch.randn(batch, model.motion_dim, generator=g),
        c_a=torch.randn(batch, 128, generator=g),
    )


def skin_frame(body, betas, pose, offsets=None):
    return body(betas=betas[None], pose=pose[None], offsets=None if offsets is None else offsets[None])


def test_stage1_is_the_lmm_body(model, lmm, body):
    codes = random_codes(model)
    out = model.decode(codes, stage=1)
    torch.testing.assert_close(out.poses, lmm.decode(codes.c_p, codes.c_m))
    assert out.offsets is None and out.vertices_clothed is None
    assert out.vertices_lmm is out.vertices_naked
    assert out.vertices_naked.shape == (2, 30, body.num_vertices, 3)
    assert out.joints.shape == (2, 30, 24, 3) and out.keypoints.shape == (2, 30, 45, 3)
    # batch item 1, frame 17 equals a direct body call (checks the (B, T) flattening)
    ref = skin_frame(body, codes.c_s[1], out.poses[1, 17])
    torch.testing.assert_close(out.vertices_naked[1, 17], ref.vertices[0])
    torch.testing.assert_close(out.keypoints[1, 17], ref.keypoints[0])


def trained_read_out(model: H4D) -> H4D:
    """Motion-Comp starts with a zero read-out (stage 2 begins at stage 1's body); give it the
    small weights one optimizer step would, so its residual and gradients are non-zero."""
    with torch.no_grad():
        model.motion_comp.gru.out.weight.normal_(0.0, 0.01, generator=torch.Generator().manual_seed(3))
    return model


def test_a_fresh_motion_comp_starts_at_the_lmm_body(body, lmm):
    model = make_model(body, lmm)
    codes = random_codes(model, seed=1)
    out = model.decode(codes, stage=2)
    assert torch.equal(out.poses, out.poses_lmm)  # stage 2's first step starts from stage 1's body
    out.vertices_naked.sum().backward()
    assert model.motion_comp.gru.out.weight.grad.abs().sum() > 0  # ... and the residual can learn


def test_stage2_adds_residual_poses_and_canonical_offsets(body, lmm):
    model = trained_read_out(make_model(body, lmm))
    codes = random_codes(model, seed=1)
    out = model.decode(codes, stage=2, with_lmm_body=True)
    assert out.offsets.shape == (2, 30, body.num_vertices, 3)
    assert (out.poses - out.poses_lmm).abs().max() > 1e-4  # Motion-Comp changed the poses
    ref = skin_frame(body, codes.c_s[0], out.poses[0, 5], out.offsets[0, 5])
    torch.testing.assert_close(out.vertices_clothed[0, 5], ref.vertices[0])
    naked = skin_frame(body, codes.c_s[0], out.poses[0, 5])
    torch.testing.assert_close(out.vertices_naked[0, 5], naked.vertices[0])
    lmm_body = skin_frame(body, codes.c_s[1], out.poses_lmm[1, 9])
    torch.testing.assert_close(out.vertices_lmm[1, 9], lmm_body.vertices[0])
    # in the rest pose, skinning is the identity: clothed - naked = the canonical offsets
    rest = model.body(betas=codes.c_s[:1], pose=torch.zeros(1, 72), offsets=out.offsets[0, :1])
    rest_naked = model.body(betas=codes.c_s[:1], pose=torch.zeros(1, 72))
    torch.testing.assert_close(rest.vertices - rest_naked.vertices, out.offsets[0, :1], atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("num_points", [7, 64])
def test_gradients_reach_every_parameter(body, lmm, num_points):
    model = trained_read_out(make_model(body, lmm))
    points = torch.randn(2, 30, num_points, 3) * 0.3
    codes, out = model(points, stage=2)
    v = body.num_vertices
    targets = Targets(betas=torch.zeros(2, 10), vertices=torch.zeros(2, 30, v, 3), offsets=torch.zeros(2, 30, v, 3))
    h4d_loss(codes, out, targets, model.config.stage2_loss)["total"].backward()
    missing = [
        n
        for n, p in model.named_parameters()
        if p.grad is None or not torch.isfinite(p.grad).all() or p.grad.abs().sum() == 0
    ]
    assert missing == []


def test_stage1_gradients_skip_only_the_stage2_networks(body, lmm):
    model = make_model(body, lmm)
    codes, out = model(torch.randn(1, 30, 20, 3), stage=1)
    v = body.num_vertices
    h4d_loss(codes, out, Targets(torch.zeros(1, 10), torch.zeros(1, 30, v, 3)), model.config.stage1_loss)[
        "total"
    ].backward()
    without = {n for n, p in model.named_parameters() if p.grad is None}
    stage2_only = ("encoder.temporal.aux_gru.", "motion_comp.", "shape_comp.")  # c_a is unused in stage 1
    assert without == {n for n, _ in model.named_parameters() if n.startswith(stage2_only)}
    assert any(n.startswith("shape_comp.decoder.") for n in without)


def test_codes_only_decoding_without_the_encoder(body, lmm):
    model = make_model(body, lmm)
    model.drop_encoder()
    assert model.encoder is None
    with pytest.raises(InputError, match="no encoder"):
        model.encode(torch.zeros(1, 30, 5, 3))
    codes = random_codes(model, batch=1)
    for t in codes.tensors():
        t.requires_grad_(True)
    out = model.decode(codes, stage=2)
    out.vertices_clothed.abs().mean().backward()
    assert all(t.grad is not None and t.grad.abs().sum() > 0 for t in codes.tensors())


def test_ablation_switches(body, lmm):
    codes_src = make_model(body, lmm)
    no_lmm = trained_read_out(make_model(body, lmm, use_lmm=False))
    assert no_lmm.lmm is None and no_lmm.motion_dim == 90
    codes = random_codes(no_lmm)
    out = no_lmm.decode(codes, stage=2)
    torch.testing.assert_close(out.poses_lmm, codes.c_p[:, None].expand(-1, 30, -1))
    assert (out.poses[:, 1:] - out.poses[:, :1]).abs().max() > 1e-4  # Motion-Comp makes the motion

    no_motion = make_model(body, lmm, use_motion_comp=False)
    out = no_motion.decode(random_codes(no_motion), stage=2)
    assert no_motion.motion_comp is None
    torch.testing.assert_close(out.poses, out.poses_lmm)
    assert out.offsets is not None

    no_shape = make_model(body, lmm, use_shape_comp=False)
    out = no_shape.decode(random_codes(no_shape), stage=2)
    assert no_shape.shape_comp is None and out.offsets is None and out.vertices_clothed is None

    per_frame = make_model(body, lmm, shape_comp_gru=False)
    out = per_frame.decode(random_codes(per_frame), stage=2)
    assert out.offsets.shape == (2, 30, body.num_vertices, 3)

    pointnet = make_model(body, lmm, temporal_encoder="pointnet")
    codes, out = pointnet(torch.randn(1, 30, 33, 3), stage=2)
    assert codes.c_m.shape == (1, codes_src.motion_dim)


def test_config_round_trip_and_validation(body, lmm):
    config = H4DConfig.narrow(use_shape_comp=False)
    from h4d.config import from_dict, to_dict

    assert from_dict(H4DConfig, to_dict(config)) == config
    assert from_dict(H4DConfig, to_dict(H4DConfig())) == H4DConfig()
    with pytest.raises(InputError, match="unknown config key"):
        from_dict(H4DConfig, {**to_dict(config), "colour": 1})
    other = LinearMotionModel.fit(motion_windows(40), 30.0, "someone-else")
    with pytest.raises(InputError, match="fitted for body"):
        H4D(H4DConfig.narrow(), body, other)


def test_bad_codes_raise_input_errors(model):
    codes = random_codes(model)
    with pytest.raises(InputError, match="c_m"):
        model.decode(Codes(codes.c_s, codes.c_p, codes.c_m[:, :-1], codes.c_a))
    with pytest.raises(InputError, match="c_a"):
        model.decode(Codes(codes.c_s, codes.c_p, codes.c_m, codes.c_a * float("nan")))
    with pytest.raises(InputError, match="stage"):
        model.decode(codes, stage=3)


def test_open_smpl_body_end_to_end(tmp_path):
    """The shipped open-smpl body: hierarchy levels as REFERENCE (6890 -> ~862) and a decode."""
    from h4d.body.model import BodyModel
    from h4d.model.lmm import LinearMotionModel

    body = BodyModel.load("open-smpl")
    lmm = LinearMotionModel.fit(motion_windows(60), 30.0, body.fingerprint)
    model = H4D(H4DConfig.narrow(), body, lmm, hierarchy_cache=tmp_path)
    sizes = model.shape_comp.decoder.level_sizes
    assert sizes[0] == body.num_vertices
    assert all(0.45 < coarse / fine < 0.55 for fine, coarse in zip(sizes, sizes[1:]))
    assert len(list(tmp_path.glob("mesh_hierarchy_*.npz"))) == 1
    with torch.no_grad():
        codes, out = model(torch.randn(1, 30, 64, 3) * 0.3, stage=2)
    assert out.vertices_clothed.shape == (1, 30, body.num_vertices, 3)
    assert torch.isfinite(out.vertices_clothed).all()


def test_state_dict_round_trip_with_the_saved_hierarchy(body, lmm, tmp_path):
    model = make_model(body, lmm)
    model.hierarchy.save(tmp_path / "hierarchy.npz")
    torch.save(model.state_dict(), tmp_path / "model.pt")
    from h4d.geometry.mesh_hierarchy import MeshHierarchy

    torch.manual_seed(123)  # different initial weights
    restored = H4D(H4DConfig.narrow(), body, lmm, hierarchy=MeshHierarchy.load(tmp_path / "hierarchy.npz"))
    restored.load_state_dict(torch.load(tmp_path / "model.pt"))
    codes = random_codes(model, seed=4)
    with torch.no_grad():
        torch.testing.assert_close(restored.decode(codes).vertices_clothed, model.decode(codes).vertices_clothed)
    assert not any("laplacian" in k or "upsample" in k for k in model.state_dict())  # sparse graphs stay out


def test_points_far_outside_a_body_are_a_clear_error(body, lmm):
    model = H4D(H4DConfig.narrow(use_shape_comp=False), body, lmm)
    for scale in (1e20, 1000.0):  # nonsense, and millimetres
        with pytest.raises(InputError, match="far outside a body's range"):
            model.encode(torch.full((1, 30, 16, 3), scale))


def test_rotation_smoothing_keeps_rotations_and_removes_jitter():
    from h4d.body.rotations import axis_angle_to_matrix
    from h4d.model.h4d import smooth_rotations

    g = torch.Generator().manual_seed(0)
    steady = torch.zeros(1, 30, 2, 3)
    steady[..., 1] = torch.linspace(0, 1.0, 30)[None, :, None]  # a steady turn
    noisy = steady + 0.05 * torch.randn(steady.shape, generator=g)
    rot_steady, rot_noisy = axis_angle_to_matrix(steady), axis_angle_to_matrix(noisy)
    assert smooth_rotations(rot_noisy, 0.0) is rot_noisy
    out = smooth_rotations(rot_noisy, 2.0)
    eye = torch.eye(3).expand_as(out)
    torch.testing.assert_close(out @ out.transpose(-1, -2), eye, atol=1e-5, rtol=0)
    assert torch.linalg.det(out).min() > 0.999
    error = lambda r: (r - rot_steady)[:, 3:-3].norm(dim=(-1, -2)).mean()  # noqa: E731 (edges excluded)
    assert error(out) < 0.5 * error(rot_noisy)
    same = smooth_rotations(axis_angle_to_matrix(torch.full((1, 30, 1, 3), 0.3)), 2.0)
    torch.testing.assert_close(same, axis_angle_to_matrix(torch.full((1, 30, 1, 3), 0.3)), atol=1e-5, rtol=0)
