"""The frame cache where its mutation run (docs/notes/mutation.md) found the first tests too
kind: the build's input checks one at a time and at their boundaries, its seeding, its
temporary folder and replacement, the body check of the mirror partners, and the mirror's
seeded draw."""

import json
import shutil

import numpy as np
import pytest
import torch

from h4d.data.frame_cache import FrameAugment, FrameCache, build_frame_cache
from h4d.errors import InputError
from conftest import toy_pose_offsets


@pytest.fixture(scope="module")
def TOY(toy_body):
    return {"body": toy_body, "pose_offsets_fn": toy_pose_offsets, "progress": False}


@pytest.fixture(scope="module")
def small(toy_dataset, TOY, tmp_path_factory):
    root, _, _ = toy_dataset
    out = tmp_path_factory.mktemp("fc") / "frames"
    build_frame_cache(root, out, frames=10, points=16, seed=4, frames_per_window=4, **TOY)
    return root, out


@pytest.mark.parametrize(("frames", "per_window", "points"), [(3, 4, 8), (4, 0, 8), (4, 4, 0)])
def test_each_bad_size_alone_is_refused_with_its_numbers(toy_dataset, TOY, tmp_path, frames, per_window, points):
    root, _, _ = toy_dataset
    message = f"^a cache needs frames >= frames_per_window >= 1 and points >= 1, got {frames}, {per_window}, {points}$"
    with pytest.raises(InputError, match=message):
        build_frame_cache(root, tmp_path / "c", frames=frames, points=points, frames_per_window=per_window, **TOY)
    assert not (tmp_path / "c").exists()


def test_the_smallest_cache_is_built(toy_dataset, TOY, tmp_path):
    """frames == frames_per_window == 1 and one point per frame: the boundary is allowed."""
    root, _, _ = toy_dataset
    out = build_frame_cache(root, tmp_path / "one", frames=1, points=1, frames_per_window=1, **TOY)
    cache = FrameCache(out)
    assert len(cache) == 1 and cache.stored_points == 1 and cache.arrays["points"].shape == (1, 1, 3)


def test_the_frame_count_is_whole_windows_and_the_meta_says_how_it_was_drawn(small):
    _, out = small
    meta = json.loads((out / "cache.json").read_text())
    assert meta["frames"] == 8  # 10 frames of 4 per window: 2 windows
    assert (meta["seed"], meta["frames_per_window"], meta["points"], meta["recombine"]) == (4, 4, 16, 0.0)
    assert meta["landmarks"] == 93 and meta["version"] == 1


def test_a_seed_draws_the_same_cache_and_another_seed_another(small, TOY, tmp_path):
    root, out = small
    again = build_frame_cache(root, tmp_path / "again", frames=10, points=16, seed=4, frames_per_window=4, **TOY)
    other = build_frame_cache(root, tmp_path / "other", frames=10, points=16, seed=5, frames_per_window=4, **TOY)
    a, b, c = FrameCache(out), FrameCache(again), FrameCache(other)
    for name in a.arrays:
        assert np.array_equal(a.arrays[name], b.arrays[name]), name
    assert not np.array_equal(a.arrays["points"], c.arrays["points"])


def test_the_windows_are_drawn_without_repeats_unless_there_are_too_few(toy_dataset, TOY, tmp_path):
    """As many windows as the training split has: each once, in the order of the seeded
    draw without replacement (frame w is window chosen[w]'s frame at epoch w); more than that
    still builds (with repeats)."""
    from h4d.data.dataset import Open4DDataset

    root, _, _ = toy_dataset
    options = {k: v for k, v in TOY.items() if k != "progress"}
    dataset = Open4DDataset(root, "train", n_points=4, frames_per_window=1, seed=6, **options)
    count = len(dataset)
    exact = FrameCache(
        build_frame_cache(root, tmp_path / "exact", frames=count, points=4, seed=6, frames_per_window=1, **TOY)
    )
    chosen = np.random.default_rng(6).choice(count, size=count, replace=False)
    for w, index in enumerate(chosen):  # frame w: window chosen[w], drawn at epoch w
        dataset.set_epoch(w)
        assert np.array_equal(exact.arrays["poses"][w], dataset[int(index)]["poses"][0].numpy()), w
    assert sorted(chosen.tolist()) == list(range(count))
    assert len({tuple(np.round(p, 4)) for p in np.array(exact.arrays["poses"])}) > count // 2  # the order shows
    more = build_frame_cache(root, tmp_path / "more", frames=count + 3, points=4, frames_per_window=1, **TOY)
    assert len(FrameCache(more)) == count + 3


def test_a_stale_partial_folder_is_replaced_and_parents_are_made(small, TOY, tmp_path):
    root, _ = small
    out = tmp_path / "deep" / "er" / "frames"
    stale = out.with_name("frames.partial")
    stale.mkdir(parents=True)
    (stale / "junk.npy").write_bytes(b"half a cache")
    build_frame_cache(root, out, frames=4, points=4, **TOY)
    assert not stale.exists() and (out / "cache.json").is_file() and not (out / "junk.npy").exists()
    assert sorted(p.name for p in out.parent.iterdir()) == ["frames"]
    # a rebuild with force replaces it whole and leaves no .old or .partial beside it
    build_frame_cache(root, out, frames=8, points=4, seed=1, force=True, **TOY)
    assert len(FrameCache(out)) == 8 and sorted(p.name for p in out.parent.iterdir()) == ["frames"]


def test_refusals_name_the_folder_and_the_fix(small, TOY, tmp_path):
    root, out = small
    precious = tmp_path / "mine"
    precious.mkdir()
    with pytest.raises(InputError) as error:
        build_frame_cache(root, precious, frames=4, points=4, force=True, **TOY)
    assert str(error.value) == f"{precious}: exists and is not a frame cache (no cache.json): refusing to replace it"
    assert error.value.path == precious
    with pytest.raises(InputError) as error:
        build_frame_cache(root, out, frames=4, points=4, **TOY)
    assert str(error.value) == f"{out}: a frame cache is already there (pass force to rebuild it)"
    assert error.value.path == out


def test_mirror_partners_come_from_the_caches_body_by_name(small, toy_body, tmp_path):
    """Without a body, the partners are computed on the body the cache names (open-smpl here,
    its landmark vertices); a body with another fingerprint is refused, naming both."""
    from h4d.body.model import BodyModel
    from h4d.data.landmarks import mirror_partners, surface_landmark_ids

    _, out = small
    copy = tmp_path / "named"
    shutil.copytree(out, copy)
    smpl = BodyModel.load("open-smpl")
    ids = surface_landmark_ids(smpl)
    meta = json.loads((copy / "cache.json").read_text())
    meta["body"] = {"name": "open-smpl", "fingerprint": smpl.fingerprint}
    meta["surface_landmark_ids"] = ids.tolist()
    (copy / "cache.json").write_text(json.dumps(meta))
    partners = FrameCache(copy).mirror_partners()
    assert torch.equal(partners, mirror_partners(smpl, ids))
    with pytest.raises(InputError) as error:
        FrameCache(copy, body=toy_body).mirror_partners()
    text = str(error.value)
    assert text == (
        f"{copy}: the cache was drawn on body open-smpl ({smpl.fingerprint}), not {toy_body.name} "
        f"({toy_body.fingerprint}): pass the cache's body"
    )
    assert error.value.path == copy


def test_the_mirror_draw_comes_from_the_generator(small, toy_body):
    _, out = small
    cache = FrameCache(out, body=toy_body)
    augment = FrameAugment(yaw=False, mirror=0.5)
    a = cache.batch(np.arange(8), 16, torch.Generator().manual_seed(11), augment)
    b = cache.batch(np.arange(8), 16, torch.Generator().manual_seed(11), augment)
    for name in ("points", "landmarks", "poses", "point_parts", "landmark_mask"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    plain = cache.batch(np.arange(8), 16, torch.Generator().manual_seed(11), FrameAugment(yaw=False))
    flipped = (a.points[:, :, 0] == -plain.points[:, :, 0]).all(dim=1) & (a.points[:, :, 0] != 0).any(dim=1)
    assert 0 < int(flipped.sum()) < 8  # some frames mirrored, some not: the draw is per frame


def _rotation_about(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula, (B, 3) unit axes and (B,) angles -> (B, 3, 3)."""
    k = torch.zeros(axis.shape[0], 3, 3)
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(1, 2)
    s, c = torch.sin(angle)[:, None, None], torch.cos(angle)[:, None, None]
    return torch.eye(3) + s * k + (1 - c) * (k @ k)


@pytest.mark.parametrize(
    ("tilt", "scale", "noise"), [(20.0, 0.1, 0.005), (0.0, 0.0, 0.0), (0.5, 0.001, 1e-4), (5.0, 0.0, 0.004)]
)
def test_the_augmentations_are_the_documented_draws_in_their_order(small, toy_body, tilt, scale, noise):
    """One seeded generator, consumed in the documented order — the point subset, then a tilt
    (a horizontal axis at a uniform heading, a uniform angle in ±tilt), a uniform turn about the
    vertical, a uniform scale in 1 ± s, Gaussian noise of sigma on the points — gives exactly the
    batch written out here from the stored frames."""
    from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle

    _, out = small
    cache = FrameCache(out, body=toy_body)
    augment = FrameAugment(yaw=True, scale=scale, noise_m=noise, tilt_deg=tilt)
    got = cache.batch(np.arange(6), 12, torch.Generator().manual_seed(8), augment)
    g = torch.Generator().manual_seed(8)
    pick = torch.rand(6, 16, generator=g).argsort(dim=1)[:, :12].numpy()
    stored = np.array(cache.arrays["points"][:6]).astype(np.float32)
    points = torch.from_numpy(stored[np.arange(6)[:, None], pick])
    marks = torch.from_numpy(np.array(cache.arrays["landmarks"][:6]))
    poses = torch.from_numpy(np.array(cache.arrays["poses"][:6]))
    turn, angle = torch.eye(3).expand(6, 3, 3), torch.full((6,), 0.1)
    if tilt > 0:  # each step draws only when it is on
        heading = torch.rand(6, generator=g) * 2 * np.pi
        angle = (torch.rand(6, generator=g) * 2 - 1) * np.radians(tilt)
        axis = torch.stack([torch.cos(heading), torch.zeros(6), torch.sin(heading)], dim=1)
        turn = _rotation_about(axis, angle)
    yaw = torch.rand(6, generator=g) * 2 * np.pi
    up = torch.tensor([0.0, 1.0, 0.0]).expand(6, 3)
    turn = turn @ _rotation_about(up, yaw)
    factor = 1.0 + (torch.rand(6, 1, 1, generator=g) * 2 - 1) * scale if scale > 0 else torch.ones(6, 1, 1)
    shake = torch.randn(6, 12, 3, generator=g) * noise if noise > 0 else torch.zeros(6, 12, 3)
    expected_points = (points @ turn.transpose(1, 2)) * factor + shake
    expected_marks = (marks @ turn.transpose(1, 2)) * factor
    root = matrix_to_axis_angle(turn @ axis_angle_to_matrix(poses[:, :3]))
    torch.testing.assert_close(got.points, expected_points, atol=1e-5, rtol=0)
    torch.testing.assert_close(got.landmarks, expected_marks, atol=1e-5, rtol=0)
    torch.testing.assert_close(axis_angle_to_matrix(got.poses[:, :3]), axis_angle_to_matrix(root), atol=1e-5, rtol=0)
    assert torch.equal(got.poses[:, 3:], poses[:, 3:])
    assert float(yaw.max() - yaw.min()) > np.pi / 2 and float(angle.abs().max()) > 0  # a real spread


@pytest.mark.parametrize("n", [8, 150])
def test_a_one_camera_view_is_the_documented_camera(n):
    """one_view_picks: per frame a draw below the probability says whether it is viewed, then a
    camera at a uniform heading, an elevation uniform in -10..30 degrees and 1.5-4 m from the
    points' centre; the pick is what that camera sees: a seeded subset when it sees at least n
    points, a seeded draw with repeats when fewer. Spheres of 200 points, half of which any
    camera sees, so where the camera is decides the pick."""
    from h4d.data.frame_cache import one_view_picks
    from h4d.geometry.visibility import visible_points

    rng = np.random.default_rng(0)
    sphere = rng.normal(size=(6, 200, 3))
    stored = (0.3 * sphere / np.linalg.norm(sphere, axis=-1, keepdims=True) + [0.0, 1.0, 0.0]).astype(np.float32)
    pick = np.tile(np.arange(n), (6, 1))
    got = one_view_picks(stored, pick, 0.6, torch.Generator().manual_seed(2))
    g = torch.Generator().manual_seed(2)
    chosen = (torch.rand(6, generator=g) < 0.6).numpy()
    draws = torch.rand(6, 3, generator=g).double().numpy()
    assert 0 < chosen.sum() < 6
    for b in range(6):
        if not chosen[b]:
            assert np.array_equal(got[b], pick[b]), b
            continue
        heading, elevation = draws[b, 0] * 2 * np.pi, np.radians(-10.0 + 40.0 * draws[b, 1])
        direction = np.array(
            [np.cos(elevation) * np.sin(heading), np.sin(elevation), np.cos(elevation) * np.cos(heading)]
        )
        camera = stored[b].mean(0) + (1.5 + 2.5 * draws[b, 2]) * direction
        seen = np.flatnonzero(visible_points(stored[b], camera))
        assert 40 < len(seen) < 160, len(seen)  # a camera sees one side
        if len(seen) >= n:
            order = torch.randperm(len(seen), generator=g)[:n].numpy()
        else:
            order = torch.randint(len(seen), (n,), generator=g).numpy()
        assert np.array_equal(got[b], seen[order]), b
    assert np.array_equal(pick, np.tile(np.arange(n), (6, 1)))  # the caller's picks are not touched


@pytest.mark.parametrize(
    ("field", "good", "bad", "message"),
    [
        ("tilt_deg", 90.0, 90.001, r"^augment tilt must be in \[0, 90\] degrees, got 90.001$"),
        ("scale", 0.499, 0.5, r"^augment scale must be in \[0, 0.5\), got 0.5$"),
        ("noise_m", 0.0999, 0.1, r"^augment noise must be in \[0, 0.1\) m, got 0.1$"),
        ("mirror", 1.0, 1.001, r"^augment mirror is a probability in \[0, 1\], got 1.001$"),
        ("view", 1.0, -0.001, r"^augment view is a probability in \[0, 1\], got -0.001$"),
    ],
)
def test_augment_ranges_at_their_bounds(field, good, bad, message):
    FrameAugment(**{field: good})
    with pytest.raises(InputError, match=message):
        FrameAugment(**{field: bad})


def test_the_cache_json_records_its_origin(small):
    import h4d

    root, out = small
    text = (out / "cache.json").read_text()
    meta = json.loads(text)
    assert text == json.dumps(meta, indent=1)  # one key per line, readable
    assert meta["h4d_version"] == h4d.__version__
    assert meta["dataset"] == str(root.resolve())
    assert meta["body"] == json.loads((root / "manifest.json").read_text())["body"]


def test_limbs_recombined_at_build_reach_the_cache(small, TOY, tmp_path):
    root, out = small
    mixed = build_frame_cache(root, tmp_path / "mixed", frames=10, points=16, seed=4, recombine=0.9, **TOY)
    assert json.loads((mixed / "cache.json").read_text())["recombine"] == 0.9
    assert not np.array_equal(FrameCache(mixed).arrays["poses"], FrameCache(out).arrays["poses"])


def test_a_build_makes_missing_parent_folders_and_leaves_no_old_copy(small, TOY, tmp_path):
    root, _ = small
    out = tmp_path / "new" / "nested" / "frames"
    build_frame_cache(root, out, frames=4, points=4, **TOY)
    assert (out / "cache.json").is_file()
    stale_old = out.with_name("frames.old")
    stale_old.mkdir()
    (stale_old / "x").write_text("left by a stopped rebuild")
    build_frame_cache(root, out, frames=4, points=4, seed=2, force=True, **TOY)
    assert sorted(p.name for p in out.parent.iterdir()) == ["frames"]


def test_a_broken_cache_is_named_with_what_is_wrong(small, tmp_path):
    _, out = small
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError) as error:
        FrameCache(empty)
    assert str(error.value) == f"{empty}: not a frame cache (no cache.json): build it with `h4d landmarks cache`"
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    (bad / "cache.json").write_text("{not json")
    with pytest.raises(InputError) as error:
        FrameCache(bad)
    assert str(error.value).startswith(f"{bad / 'cache.json'}: cache.json is unreadable: Expecting property name")
    meta = json.loads((out / "cache.json").read_text())
    (bad / "cache.json").write_text(json.dumps({**meta, "version": 7, "h4d_version": "9.9.9"}))
    with pytest.raises(InputError) as error:
        FrameCache(bad)
    text = str(error.value)
    assert text.startswith(f"{bad / 'cache.json'}: frame cache version 7 (written by h4d 9.9.9); this h4d (")
    assert text.endswith(") reads version 1: rebuild it with `h4d landmarks cache`")
    (bad / "cache.json").write_text(json.dumps(meta))
    np.save(bad / "poses.npy", np.zeros((8, 70), np.float32))
    with pytest.raises(InputError) as error:
        FrameCache(bad)
    assert str(error.value) == f"{bad / 'poses.npy'}: holds float32[8, 70], expected float32[8, 72]"


def test_the_mirror_image_pose_and_parts_are_the_partners_reflected(small, toy_body):
    """Mirrored frames: each joint takes its partner's rotation with (x, y, z) -> (x, -y, -z),
    and each point's part becomes its partner's."""
    _, out = small
    cache = FrameCache(out, body=toy_body)
    partners = cache.mirror_partners()
    plain = cache.batch(np.arange(8), 16, torch.Generator().manual_seed(3), FrameAugment(yaw=False))
    flipped = cache.batch(np.arange(8), 16, torch.Generator().manual_seed(3), FrameAugment(yaw=False, mirror=1.0))
    joint = partners[:24]
    expected = (plain.poses.reshape(8, 24, 3)[:, joint] * torch.tensor([1.0, -1.0, -1.0])).reshape(8, 72)
    assert torch.equal(flipped.poses, expected)
    assert torch.equal(flipped.point_parts, joint[plain.point_parts])
    assert bool((plain.point_parts == 0).any()) and not torch.equal(joint, torch.arange(24))


def test_batch_boundaries_its_default_generator_and_its_messages(small, toy_body):
    _, out = small
    cache = FrameCache(out, body=toy_body)
    assert isinstance(cache.arrays["points"], np.memmap)  # read at compute speed, not loaded
    one = cache.batch(np.array([0]), 1, torch.Generator().manual_seed(0), None)
    assert one.points.shape == (1, 1, 3)
    default = cache.batch(np.arange(4), 8, None, FrameAugment())
    assert torch.equal(default.points, cache.batch(np.arange(4), 8, None, FrameAugment()).points)
    assert torch.equal(
        default.points, cache.batch(np.arange(4), 8, torch.Generator().manual_seed(0), FrameAugment()).points
    )
    views = [cache.batch(np.arange(4), 8, torch.Generator().manual_seed(4), FrameAugment(view=1.0)) for _ in range(2)]
    assert torch.equal(views[0].points, views[1].points)
    for indices, n, message in (
        (np.array([], dtype=np.int64), 8, r"frame indices must be in \[0, 8\), got none$"),
        (np.array([8]), 8, r"frame indices must be in \[0, 8\), got 8..8$"),
        (np.array([-1, 2]), 8, r"frame indices must be in \[0, 8\), got -1..2$"),
        (np.array([0]), 0, r"n_points must be in \[1, 16\], got 0$"),
        (np.array([0]), 17, r"n_points must be in \[1, 16\], got 17$"),
    ):
        with pytest.raises(InputError, match=message) as error:
            cache.batch(indices, n)
        assert error.value.path == out


def test_a_truncated_array_is_named(small, tmp_path):
    _, out = small
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    (bad / "landmarks.npy").write_bytes((bad / "landmarks.npy").read_bytes()[:100])
    with pytest.raises(InputError, match="the frame cache's landmarks") as error:
        FrameCache(bad)
    assert error.value.path == bad / "landmarks.npy"
