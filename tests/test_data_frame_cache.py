"""h4d.data.frame_cache: a cache holds what the dataset gives, augments exactly, and refuses
to replace what is not a cache."""

import json

import numpy as np
import pytest
import torch

from h4d.body.rotations import axis_angle_to_matrix
from h4d.data.frame_cache import FrameAugment, FrameCache, build_frame_cache
from h4d.data.landmarks import landmarks, surface_landmark_ids
from h4d.errors import InputError
from conftest import toy_pose_offsets


@pytest.fixture(scope="module")
def TOY(toy_body):
    return {"body": toy_body, "pose_offsets_fn": toy_pose_offsets}


@pytest.fixture(scope="module")
def toy_cache(toy_dataset, TOY, tmp_path_factory):
    root, _, _ = toy_dataset
    out = tmp_path_factory.mktemp("cache") / "frames"
    build_frame_cache(root, out, frames=40, points=64, seed=3, frames_per_window=4, progress=False, **TOY)
    return out


def test_the_cache_holds_the_bodies_the_dataset_poses(toy_cache, toy_body):
    cache = FrameCache(toy_cache)
    assert len(cache) == 40 and cache.stored_points == 64
    ids = surface_landmark_ids(toy_body)
    assert cache.meta["surface_landmark_ids"] == ids.tolist()
    arrays = cache.arrays
    for frame in (0, 13, 39):
        betas = torch.from_numpy(np.array(arrays["betas"][frame]))[None]
        pose = torch.from_numpy(np.array(arrays["poses"][frame]))[None]
        out = toy_body(betas, pose)
        expected = landmarks(out.joints, out.vertices, ids)[0]
        # translation-free frames: the stored landmarks are the body's own, to float16-free precision
        assert torch.allclose(torch.from_numpy(np.array(arrays["landmarks"][frame])), expected, atol=1e-5)
        # every stored point lies on the posed (clothed) toy body: within the clothing offsets of a cube
        points = torch.from_numpy(arrays["points"][frame].astype(np.float32))
        nearest = torch.cdist(points, out.vertices[0]).min(dim=1).values
        assert float(nearest.max()) < 0.12
    assert set(np.unique(arrays["point_parts"])) <= set(range(24))


def test_yaw_turns_points_landmarks_and_root_together(toy_cache, toy_body):
    cache = FrameCache(toy_cache)
    plain = cache.batch(np.arange(8), 64, torch.Generator().manual_seed(5), None)
    turned = cache.batch(np.arange(8), 64, torch.Generator().manual_seed(5), FrameAugment(yaw=True))
    # same point subset (the draw comes first), so the turn is one rotation per frame about +Y
    for b in range(8):
        rotation, *_ = np.linalg.lstsq(plain.points[b].numpy(), turned.points[b].numpy(), rcond=None)
        rotation = torch.from_numpy(rotation).T.float()
        assert torch.allclose(rotation @ rotation.T, torch.eye(3), atol=1e-3)
        assert abs(float(rotation[1, 1]) - 1.0) < 1e-3  # about the vertical
        assert torch.allclose(turned.landmarks[b], plain.landmarks[b] @ rotation.T, atol=1e-4)
        root = axis_angle_to_matrix(turned.poses[b, :3])
        assert torch.allclose(root, rotation @ axis_angle_to_matrix(plain.poses[b, :3]), atol=1e-4)
        assert torch.equal(turned.poses[b, 3:], plain.poses[b, 3:])
    # the turned pose really poses the turned landmarks (up to the translation of the rest pelvis)
    out = toy_body(turned.betas, turned.poses)
    posed = landmarks(out.joints, out.vertices, surface_landmark_ids(toy_body))
    shift = (turned.landmarks - posed)[:, :1]
    assert torch.allclose(posed + shift, turned.landmarks, atol=1e-4)


def test_scale_and_noise(toy_cache):
    cache = FrameCache(toy_cache)
    plain = cache.batch(np.arange(4), 64, torch.Generator().manual_seed(1), None)
    scaled = cache.batch(np.arange(4), 64, torch.Generator().manual_seed(1), FrameAugment(yaw=False, scale=0.2))
    ratio = scaled.landmarks.norm(dim=-1) / plain.landmarks.norm(dim=-1)
    assert torch.allclose(ratio, ratio[:, :1].expand_as(ratio), atol=1e-4)  # one scale per frame
    assert float((ratio[:, 0] - 1).abs().max()) <= 0.2 + 1e-6
    assert torch.allclose(scaled.points, plain.points * ratio[:, :1, None], atol=1e-5)
    noisy = cache.batch(np.arange(4), 64, torch.Generator().manual_seed(1), FrameAugment(yaw=False, noise_m=0.01))
    assert torch.equal(noisy.landmarks, plain.landmarks)
    assert 0.007 < float((noisy.points - plain.points).std()) < 0.013


def test_bad_requests_and_folders(toy_cache, toy_dataset, TOY, tmp_path):
    cache = FrameCache(toy_cache)
    with pytest.raises(InputError, match="frame indices"):
        cache.batch(np.array([40]), 8)
    with pytest.raises(InputError, match="n_points"):
        cache.batch(np.array([0]), 65)
    root, _, _ = toy_dataset
    precious = tmp_path / "mine"
    precious.mkdir()
    (precious / "thesis.tex").write_text("do not delete")
    with pytest.raises(InputError, match="not a frame cache"):
        build_frame_cache(root, precious, frames=8, points=8, progress=False, force=True, **TOY)
    assert (precious / "thesis.tex").read_text() == "do not delete"
    with pytest.raises(InputError, match="already there"):
        build_frame_cache(root, toy_cache, frames=8, points=8, progress=False, **TOY)
    with pytest.raises(InputError, match="not a frame cache"):
        FrameCache(precious)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "cache.json").write_text(json.dumps({"version": 1, "frames": 4, "points": 8, "landmarks": 93}))
    with pytest.raises(InputError, match="points.npy"):
        FrameCache(broken)


def test_mirror_reflects_points_and_swaps_the_partnered_landmarks(toy_cache, toy_body):
    from h4d.data.landmarks import mirror_partners

    cache = FrameCache(toy_cache, body=toy_body)
    partners = mirror_partners(toy_body, torch.as_tensor(cache.meta["surface_landmark_ids"]))
    assert torch.equal(cache.mirror_partners(), partners)
    plain = cache.batch(np.arange(8), 64, torch.Generator().manual_seed(5), None)
    assert plain.landmark_mask is None
    flipped = cache.batch(np.arange(8), 64, torch.Generator().manual_seed(5), FrameAugment(yaw=False, mirror=1.0))
    reflect = torch.tensor([-1.0, 1.0, 1.0])
    assert torch.equal(flipped.points, plain.points * reflect)
    valid = partners >= 0
    assert torch.equal(flipped.landmark_mask, valid[None].expand(8, -1))
    assert torch.equal(flipped.landmarks[:, valid], (plain.landmarks[:, partners[valid]] * reflect))
    # the joints swap sides: the left hip (1) of the mirror image is the reflected right hip (2)
    assert torch.equal(flipped.landmarks[:, 1], plain.landmarks[:, 2] * reflect)
    assert torch.equal(flipped.landmarks[:, 0], plain.landmarks[:, 0] * reflect)
    # the pose's exactness is tested on open-smpl-lite below (the toy body's shape is not symmetric)
    # half the frames at 0.5, each frame flipped whole
    half = cache.batch(np.arange(40), 64, torch.Generator().manual_seed(2), FrameAugment(yaw=False, mirror=0.5))
    flipped_rows = ~half.landmark_mask.all(dim=1) if not bool(valid.all()) else None
    if flipped_rows is not None:
        assert 8 <= int(flipped_rows.sum()) <= 32


def test_the_mirrored_pose_poses_the_mirror_image_of_open_smpl():
    """The augmentation is exact where it claims to be: on open-smpl-lite the body posed by the
    mirrored pose has the reflected joints (to float precision) and the reflected partnered
    surface landmarks (within the partner tolerance)."""
    from h4d.body.model import BodyModel
    from h4d.data.landmarks import MIRROR_TOLERANCE_M, mirror_partners

    body = BodyModel.load("open-smpl-lite")
    ids = surface_landmark_ids(body)
    partners = mirror_partners(body, ids)
    assert int((partners >= 0).sum()) >= 50  # the joints and most keypoints and markers
    assert torch.equal(
        partners[:24],
        torch.as_tensor([0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 11, 10, 12, 14, 13, 15, 17, 16, 19, 18, 21, 20, 23, 22]),
    )
    g = torch.Generator().manual_seed(0)
    betas = torch.randn(4, 10, generator=g)
    poses = torch.randn(4, 72, generator=g) * 0.4
    mirrored = (poses.reshape(4, 24, 3)[:, partners[:24]] * torch.tensor([1.0, -1.0, -1.0])).reshape(4, 72)
    out, out_m = body(betas, poses), body(betas, mirrored)
    marks = landmarks(out.joints[:, :24], out.vertices, ids)
    marks_m = landmarks(out_m.joints[:, :24], out_m.vertices, ids)
    valid = partners >= 0
    expected = marks[:, partners.clamp_min(0)] * torch.tensor([-1.0, 1.0, 1.0])
    rel = lambda m: m - m[:, :1]  # noqa: E731 - the pelvis of a mirrored shape moves by its own asymmetry
    error = (rel(marks_m) - rel(expected)).norm(dim=-1)[:, valid]
    assert float(error[:, :24].max()) < 1e-3
    assert float(error.max()) < 2.5 * MIRROR_TOLERANCE_M
    # and a wrongly mirrored pose (axis not flipped) is far from it: the test can fail
    wrong = poses.reshape(4, 24, 3)[:, partners[:24]].reshape(4, 72)
    out_w = body(betas, wrong)
    error_w = (rel(out_w.joints[:, :24]) - rel(expected[:, :24])).norm(dim=-1)
    assert float(error_w.max()) > 0.05


def test_tilt_turns_about_a_horizontal_axis(toy_cache):
    cache = FrameCache(toy_cache)
    plain = cache.batch(np.arange(8), 64, torch.Generator().manual_seed(5), None)
    tilted = cache.batch(np.arange(8), 64, torch.Generator().manual_seed(5), FrameAugment(yaw=False, tilt_deg=30.0))
    angles = []
    for b in range(8):
        rotation, *_ = np.linalg.lstsq(plain.points[b].numpy(), tilted.points[b].numpy(), rcond=None)
        rotation = torch.from_numpy(rotation).T.float()
        assert torch.allclose(rotation @ rotation.T, torch.eye(3), atol=1e-3)
        angle = torch.rad2deg(torch.arccos(rotation[1, 1].clamp(-1, 1)))  # how far up moved
        angles.append(float(angle))
        assert torch.allclose(tilted.landmarks[b], plain.landmarks[b] @ rotation.T, atol=1e-4)
        root = axis_angle_to_matrix(tilted.poses[b, :3])
        assert torch.allclose(root, rotation @ axis_angle_to_matrix(plain.poses[b, :3]), atol=1e-4)
    assert max(angles) <= 30.0 + 0.1 and max(angles) > 5.0
    with pytest.raises(InputError, match="tilt"):
        FrameAugment(tilt_deg=120.0)
    with pytest.raises(InputError, match="mirror"):
        FrameAugment(mirror=1.5)


def test_a_one_camera_view_draws_stored_points_with_their_parts(toy_cache):
    cache = FrameCache(toy_cache)
    stored = cache.arrays["points"][:8].astype(np.float32)
    plain = cache.batch(np.arange(8), 48, torch.Generator().manual_seed(2), FrameAugment(yaw=False))
    viewed = cache.batch(np.arange(8), 48, torch.Generator().manual_seed(2), FrameAugment(yaw=False, view=1.0))
    assert viewed.points.shape == plain.points.shape and torch.equal(viewed.landmarks, plain.landmarks)
    assert not torch.equal(viewed.points, plain.points)
    for b in range(8):  # every point is a stored point of its own frame, with its own part
        match = np.abs(viewed.points[b].numpy()[:, None] - stored[b][None]).max(-1) < 1e-6  # (48, 64)
        assert match.any(1).all()
        assert np.array_equal(viewed.point_parts[b].numpy(), cache.arrays["point_parts"][b][match.argmax(1)])
    with pytest.raises(InputError, match="view"):
        FrameAugment(view=2.0)


def test_a_one_camera_view_of_a_ball_is_one_cap():
    from h4d.data.frame_cache import one_view_picks

    rng = np.random.default_rng(4)
    ball = rng.normal(size=(6, 2000, 3))
    ball = 0.5 * ball / np.linalg.norm(ball, axis=-1, keepdims=True) + np.array([0.0, 1.0, 0.0])
    pick = np.stack([rng.permutation(2000)[:1024] for _ in range(6)])
    viewed = one_view_picks(ball.astype(np.float32), pick, 1.0, torch.Generator().manual_seed(0))
    for b in range(6):
        unique = np.unique(viewed[b])
        directions = ball[b, unique] - [0.0, 1.0, 0.0]
        axis = directions.mean(0) / np.linalg.norm(directions.mean(0))
        # a ball of radius 0.5 seen from 1.5-4 m shows a cap of 16-35 % of its surface
        assert 0.15 * 2000 < len(unique) < 0.4 * 2000
        assert (directions @ axis).min() > 0.0  # all on the side the view faces
        assert len(viewed[b]) == 1024  # fewer seen than asked: drawn with repeats
    assert np.array_equal(one_view_picks(ball.astype(np.float32), pick, 0.0, torch.Generator()), pick)
    half = one_view_picks(ball.astype(np.float32), pick, 0.5, torch.Generator().manual_seed(1))
    assert 0 < sum(not np.array_equal(half[b], pick[b]) for b in range(6)) < 6
