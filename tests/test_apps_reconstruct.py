"""Reconstruction of a user's sequence: translation recovered by centring, long
sequences in cross-faded windows, and the retargeting code swap."""

import numpy as np
import pytest
import torch

from h4d.apps.reconstruct import reconstruct
from h4d.apps.retarget import retarget, swap_codes
from h4d.apps.translation import surface_centroids
from h4d.model.h4d import Codes


def _frames(dataset_item, shift=np.zeros(3)):
    return [p + t + shift for p, t in zip(dataset_item["points"].numpy(), dataset_item["trans"].numpy())]


def test_a_moved_sequence_moves_the_reconstruction_with_it(toy_dataset, toy_body, toy_model):
    from h4d.data.dataset import Open4DDataset
    from conftest import toy_pose_offsets

    root, _, _ = toy_dataset
    item = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)[0]
    a = reconstruct(toy_model, _frames(item), progress=False)
    shift = np.array([3.0, -1.0, 7.0])
    b = reconstruct(toy_model, _frames(item, shift), progress=False)
    np.testing.assert_allclose(b.vertices_clothed, a.vertices_clothed + shift, atol=2e-4)
    np.testing.assert_allclose(b.translation, a.translation + shift, atol=2e-4)
    # the translation puts the decoded surface's centroid on the points' mean
    centroid = surface_centroids(torch.as_tensor(a.vertices_clothed), toy_body.faces).numpy()
    means = np.stack([f.mean(0) for f in _frames(item)])
    np.testing.assert_allclose(centroid, means, atol=1e-3)


def test_long_and_short_sequences(toy_dataset, toy_body, toy_model):
    from h4d.data.dataset import Open4DDataset
    from conftest import toy_pose_offsets

    root, _, _ = toy_dataset
    ds = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    frames = _frames(ds[0]) + _frames(ds[1])[:20]  # 50 frames, of different point counts
    frames[7] = frames[7][:100]
    long = reconstruct(toy_model, frames, overlap=10, progress=False)
    assert [w.start for w in long.windows] == [0, 20] and long.vertices_naked.shape[0] == 50
    short = reconstruct(toy_model, frames[:12], progress=False)
    assert short.vertices_clothed.shape[0] == 12 and len(short.windows) == 1
    # frames only one window covers are that window's output, moved to the world; the overlap
    # 20-29 lies between the two windows' answers (a cross-fade)
    first, second = long.windows
    world = [w.vertices_clothed + w.translation[:, None] for w in long.windows]
    np.testing.assert_allclose(long.vertices_clothed[:20], world[0][:20], atol=1e-6)
    np.testing.assert_allclose(long.vertices_clothed[30:], world[1][10:], atol=1e-6)
    np.testing.assert_array_equal(long.poses[:20], first.poses[:20])
    np.testing.assert_array_equal(long.poses[30:], second.poses[10:])
    low, high = np.minimum(world[0][20:], world[1][:10]), np.maximum(world[0][20:], world[1][:10])
    assert ((long.vertices_clothed[20:30] >= low - 1e-6) & (long.vertices_clothed[20:30] <= high + 1e-6)).all()
    assert np.isfinite(short.vertices_clothed).all()
    missing = list(frames[:30])
    missing[10:15] = [None] * 5
    gaps = reconstruct(toy_model, missing, progress=False)
    assert not gaps.observed[10:15].any() and gaps.observed[:10].all()


def test_a_fit_keeps_the_feed_forward_answer_it_started_from(toy_dataset, toy_body, toy_model):
    from h4d.data.dataset import Open4DDataset
    from h4d.fit.autodecode import FitConfig
    from conftest import toy_pose_offsets

    root, _, _ = toy_dataset
    ds = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    frames = _frames(ds[0]) + _frames(ds[1])[:15]  # 45 frames: two windows, cross-faded
    fit = FitConfig(iterations=3, surface_points=64, clothed_frames=2)
    fitted = reconstruct(toy_model, frames, refine=fit, seed=4, progress=False)
    plain = reconstruct(toy_model, frames, seed=4, progress=False)
    assert plain.feed_forward is None and fitted.feed_forward is not None
    ff = fitted.feed_forward
    for name in ("translation", "vertices_clothed", "vertices_naked", "keypoints", "poses", "betas"):
        np.testing.assert_array_equal(getattr(ff, name), getattr(plain, name), err_msg=name)
    assert [w.start for w in ff.windows] == [w.start for w in plain.windows] == [0, 15]
    for a, b in zip(ff.windows, plain.windows):
        assert torch.equal(a.codes.c_m, b.codes.c_m) and torch.equal(a.codes.c_s, b.codes.c_s)
    # and the fit moved away from it
    assert np.abs(fitted.vertices_naked - ff.vertices_naked).max() > 1e-5
    random_start = reconstruct(toy_model, frames[:30], refine=fit, init="random", progress=False)
    assert random_start.feed_forward is None  # no encoder answer to keep


def test_retargeting_swaps_the_codes_as_the_paper(toy_dataset, toy_body, toy_model):
    g = torch.Generator().manual_seed(0)
    make = lambda: Codes(*(torch.randn(1, n, generator=g) for n in (10, 72, toy_model.motion_dim, 128)))  # noqa: E731
    identity, motion = make(), make()
    codes, shape_aux = swap_codes(identity, motion)
    assert codes.c_s is identity.c_s and shape_aux is identity.c_a
    assert codes.c_p is motion.c_p and codes.c_m is motion.c_m and codes.c_a is motion.c_a
    with torch.no_grad():
        swapped = toy_model.decode(codes, 2, shape_aux=shape_aux)
        offsets = toy_model.shape_comp(identity.c_a, swapped.poses)  # Shape-Comp reads the identity's c_a
        poses = toy_model.decode(Codes(identity.c_s, motion.c_p, motion.c_m, motion.c_a), 2).poses
    torch.testing.assert_close(swapped.offsets, offsets)
    torch.testing.assert_close(swapped.poses, poses)  # Motion-Comp reads the motion's


def test_retarget_end_to_end(toy_dataset, toy_body, toy_model):
    from h4d.data.dataset import Open4DDataset
    from conftest import toy_pose_offsets

    root, _, _ = toy_dataset
    ds = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    out = retarget(toy_model, _frames(ds[0]), _frames(ds[1]) + _frames(ds[2])[:10], progress=False)
    assert out.vertices_clothed.shape[0] == 40
    np.testing.assert_allclose(
        out.translation,
        reconstruct(toy_model, _frames(ds[1]) + _frames(ds[2])[:10], progress=False).translation,
        atol=1e-5,
    )


def test_a_one_sided_view_is_placed_against_the_part_its_camera_sees(toy_dataset, toy_body, toy_model):
    from h4d.apps.translation import seen_surface_centroids
    from h4d.data.dataset import Open4DDataset
    from h4d.errors import InputError
    from h4d.geometry.visibility import visible_points
    from conftest import toy_pose_offsets

    root, _, _ = toy_dataset
    item = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)[0]
    frames = _frames(item)
    cameras = np.stack([f.mean(0) + [0.0, 0.3, 2.5] for f in frames])[:, None]  # one camera in front
    seen = [f[visible_points(f, c[0])] for f, c in zip(frames, cameras)]
    placed = reconstruct(toy_model, seen, partial=True, viewpoints=cameras, progress=False)
    # the translation puts the centroid of the part the camera sees on the points' mean
    local = torch.as_tensor(placed.vertices_clothed - placed.translation[:, None])
    centroid = seen_surface_centroids(local, toy_body.faces, cameras - placed.translation[:, None]).numpy()
    means = np.stack([f.mean(0) for f in seen])
    gap = np.linalg.norm(centroid + placed.translation - means, axis=1)  # (the estimate's 3 rounds
    assert np.median(gap) < 2e-3 and gap.max() < 3e-2  # move the camera too: not every frame settles)
    # without the camera the whole surface's centroid goes to the seen points' mean: the body
    # moves towards the camera, by about the gap between the two centroids
    unplaced = reconstruct(toy_model, seen, partial=True, progress=False)
    whole = surface_centroids(torch.as_tensor(unplaced.vertices_clothed), toy_body.faces).numpy()
    np.testing.assert_allclose(whole, means, atol=5e-3)
    towards = (placed.translation - unplaced.translation)[:, 2]
    assert np.median(towards) < -0.04 and (towards < 0).all()  # the placed body sits further from the camera (+z)
    with pytest.raises(InputError, match=r"viewpoints must be \(30, cameras, 3\)"):
        reconstruct(toy_model, seen, partial=True, viewpoints=cameras[:, 0], progress=False)


@pytest.mark.parametrize(
    ("options", "one_sided"),
    [
        ({}, False),
        ({"partial": True}, True),
        ({"viewpoints": "front"}, True),
        ({"partial": True, "viewpoints": "front and back"}, True),
        ({"partial": True, "viewpoints": "three round"}, False),
    ],
)
def test_one_sided_input_reaches_the_encoder_as_such(toy_dataset, toy_body, toy_model, monkeypatch, options, one_sided):
    """partial points or known cameras: every encode pass is told the input is one-sided (the
    model then reads it with its view estimator, if it has one), except when the cameras
    surround the person (three evenly round: a whole cloud; two opposite ones are not)."""
    from h4d.data.dataset import Open4DDataset
    from conftest import toy_pose_offsets

    root, _, _ = toy_dataset
    item = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)[0]
    frames = _frames(item)
    rigs = {"front": [0.0], "front and back": [0.0, 180.0], "three round": [0.0, 120.0, 240.0]}
    if options.get("viewpoints") in rigs:
        turns = np.radians(rigs[options["viewpoints"]])
        ring = np.stack([2.5 * np.sin(turns), np.full_like(turns, 0.3), 2.5 * np.cos(turns)], axis=-1)
        options = {**options, "viewpoints": np.stack([f.mean(0) + ring for f in frames])}
    seen, real = [], toy_model.encode_with_landmarks

    def recording(points, landmarks=None, one_sided=False):
        seen.append(one_sided)
        return real(points, landmarks, one_sided)

    monkeypatch.setattr(toy_model, "encode_with_landmarks", recording)
    reconstruct(toy_model, frames, progress=False, **options)
    assert len(seen) == 3 and seen == [one_sided] * 3  # the translation estimate's three passes
