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
