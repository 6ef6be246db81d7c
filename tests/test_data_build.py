import json

import numpy as np
import pytest
import torch

from conftest import make_toy_inputs, toy_pose_offsets
from h4d.data import store
from h4d.data.build import BuildConfig, build_dataset
from h4d.data.compose import pose_window, seed_for
from h4d.data.windows import FIRST_START, WINDOW
from h4d.errors import InputError
from h4d.geometry.sampling import sample_surface


def test_manifest_and_counts(toy_dataset):
    root, inputs, config = toy_dataset
    m = store.load_manifest(root)
    assert m["body"]["fingerprint"] == inputs.body.fingerprint
    assert m["counts"]["clips"] == {"train": 3, "test": 2, "novel": 1}
    # train clips 80, 100, 60 frames: starts 15..T-30 -> 36 + 56 + 16 windows before the val slice
    w = store.load_windows(root)
    assert len(w["val"]) == 5
    # exactly the candidate starts that share no frame with a validation window of the same clip
    lengths = np.array(inputs.clips.lengths())
    expected = {
        (c, s)
        for c in np.flatnonzero(inputs.clips.splits == "train")
        for s in range(FIRST_START, lengths[c] - WINDOW + 1)
        if not any(vc == c and abs(int(vs) - s) < WINDOW for vc, vs, *_ in w["val"])
    }
    assert 108 - 5 * 59 <= len(expected) < 108
    assert {(int(c), int(s)) for c, s in w["train"]} == expected and len(w["train"]) == len(expected)
    assert m["counts"]["windows"]["train"] == len(w["train"])
    assert len(w["test"]) == 6 and len(w["test_id"]) == 4
    # novel clip of 110 frames: non-overlapping starts 15, 45 (75 would end at 105 <= 110: also)
    assert w["novel"][:, 1].tolist() == [15, 45, 75]
    assert m["eval_sets"]["test"]["tasks"]["temporal_completion"] == [0, 6]


def test_windows_respect_splits(toy_dataset):
    root, inputs, _ = toy_dataset
    clips, ids = inputs.clips, inputs.identities
    w = store.load_windows(root)
    lengths = np.array(clips.lengths())
    for name, motion, identity in [
        ("val", "train", "train"),
        ("test", "test", "train"),
        ("test_id", "test", "test"),
        ("novel", "novel", "train"),
    ]:
        win = w[name]
        assert (clips.splits[win[:, 0]] == motion).all(), name
        assert (ids.splits[win[:, 2]] == identity).all(), name
        assert (win[:, 1] >= FIRST_START).all() and (win[:, 1] + WINDOW <= lengths[win[:, 0]]).all()
    train = w["train"]
    assert (clips.splits[train[:, 0]] == "train").all() and (train[:, 1] >= FIRST_START).all()
    for clip, start, _ in w["val"]:  # no training window shares a frame with a validation window
        same = train[train[:, 0] == clip]
        assert (np.abs(same[:, 1] - start) >= WINDOW).all()
    obs = w["test.completion_observed"]
    assert obs.shape == (6, WINDOW) and (obs.sum(1) == 15).all()
    pairs = w["test.retarget_pairs"]
    assert len(pairs) == 6 and (pairs[:, 0] != pairs[:, 1]).all()


def test_stored_points_lie_on_clothed_mesh_without_translation(toy_dataset, toy_body):
    root, inputs, config = toy_dataset
    points = store.load_points(root, "test")
    assert points.dtype == np.float16 and points.shape == (6, WINDOW, 256, 3)
    win = store.load_windows(root)["test"]
    clip, start, identity = win[2]
    poses, trans = inputs.clips.window(clip, start, WINDOW)
    meshes = pose_window(
        toy_body,
        toy_pose_offsets,
        int(identity),
        torch.from_numpy(inputs.identities.betas[identity]),
        torch.from_numpy(inputs.identities.offsets[identity]),
        torch.from_numpy(poses),
    )
    # re-sampling with the documented seed rule reproduces the stored points (float16 rounding)
    g = torch.Generator().manual_seed(seed_for(config.points_seed, 0, 2))
    again = sample_surface(meshes["vertices_clothed"], toy_body.faces, 256, g).numpy()
    assert np.abs(points[2].astype(np.float32) - again).max() < 2e-3
    # the toy clips are 5 m from the origin, so the match above proves the stored points carry
    # no translation; the clip's translation is the toy's x = 5 + 1.2 t, z = -3
    np.testing.assert_allclose(trans[:, 2], -3.0, atol=1e-6)
    assert trans[:, 0].min() >= 5.0 - 1e-6
    assert np.abs(points[..., [0, 2]].astype(np.float32)).max() < 1.5  # bodies at the origin, not at x = 5


def test_build_is_deterministic_and_seeded(tmp_path, toy_body):
    config = BuildConfig(n_points=64, n_val=3, eval_counts={"test": 3, "test_id": 2, "novel": None})
    a, b = tmp_path / "a", tmp_path / "b"
    build_dataset(make_toy_inputs(toy_body), a, config)
    build_dataset(make_toy_inputs(toy_body), b, config)
    wa, wb = store.load_windows(a), store.load_windows(b)
    for key in wa:
        assert np.array_equal(wa[key], wb[key]), key
    assert np.array_equal(store.load_points(a, "test"), store.load_points(b, "test"))
    c = tmp_path / "c"
    build_dataset(
        make_toy_inputs(toy_body),
        c,
        BuildConfig(n_points=64, n_val=3, points_seed=9, eval_counts={"test": 3, "test_id": 2, "novel": None}),
    )
    assert np.array_equal(store.load_windows(c)["test"], wa["test"])
    assert not np.array_equal(store.load_points(c, "test"), store.load_points(a, "test"))
    assert not any(p.name.endswith(".tmp") for p in a.rglob("*"))  # atomic writes leave no temporaries


def test_validation_is_capped_on_small_motion_sets(tmp_path, toy_body):
    # 108 toy training windows: 100 validation windows (the default) would leave none to
    # train on; the cap is max(5, 1 % of the training windows)
    m = build_dataset(
        make_toy_inputs(toy_body),
        tmp_path,
        BuildConfig(n_points=16, eval_counts={"test": 2, "test_id": 2, "novel": None}),
    )
    assert m["counts"]["windows"]["val"] == 5 and m["counts"]["windows"]["train"] > 0
    assert "novel" in m["window_rules"] and "non-overlapping" in m["window_rules"]["novel"]


def test_bad_inputs_raise(tmp_path, toy_body):
    inputs = make_toy_inputs(toy_body)
    inputs.identities.offsets = inputs.identities.offsets[:, :10]
    with pytest.raises(InputError, match="offsets"):
        build_dataset(inputs, tmp_path / "x", BuildConfig(n_points=16))
    inputs = make_toy_inputs(toy_body)
    inputs.identities.splits[:] = "train"
    with pytest.raises(InputError, match="test"):
        build_dataset(inputs, tmp_path / "y", BuildConfig(n_points=16))


def test_readers_reject_corrupt_folders(tmp_path, toy_dataset):
    root, _, _ = toy_dataset
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "clips.npz").write_bytes((root / "clips.npz").read_bytes()[:200])
    with pytest.raises(InputError, match="clips.npz"):
        store.load_clips(bad)
    with np.load(root / "clips.npz") as z:
        arrays = dict(z)
    arrays["poses"] = arrays["poses"].copy()
    arrays["poses"][3, 5] = np.nan
    store.save_npz_atomic(bad / "clips.npz", **arrays)
    with pytest.raises(InputError, match="NaN"):
        store.load_clips(bad)
    del arrays["trans"]
    store.save_npz_atomic(bad / "clips.npz", **arrays)
    with pytest.raises(InputError, match="missing keys"):
        store.load_clips(bad)
    (bad / "manifest.json").write_text('{"format_version": 1,\n "body": ')
    with pytest.raises(InputError, match="manifest.json:2"):
        store.load_manifest(bad)
    with pytest.raises(InputError, match="missing"):
        store.load_identities(bad)
    m = json.loads((root / "manifest.json").read_text())
    del m["seeds"]
    (bad / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InputError, match="seeds"):
        store.load_manifest(bad)


def test_stats(toy_dataset):
    from h4d.data.stats import dataset_stats, format_stats

    root, inputs, _ = toy_dataset
    s = dataset_stats(root)
    assert s["motion"]["train"] == {"clips": 3, "frames": 240, "hours": round(240 / 30 / 3600, 4)}
    assert s["motion"]["novel"]["frames"] == 110
    assert s["windows"]["test"] == 6 and s["windows"]["novel"] == 3
    assert s["identities"] == {"train": 3, "test": 2}
    assert "train" in format_stats(s)


def test_ragged_identity_extras_roundtrip(tmp_path, toy_body):
    ids = make_toy_inputs(toy_body).identities
    ids.extras = {
        "rows": [np.arange(k * 3, dtype=np.float32).reshape(k, 3) for k in range(len(ids))],
        "count": [np.asarray(7 + k) for k in range(len(ids))],
    }
    store.save_identities(tmp_path / "identities.npz", ids)
    back = store.load_identities(tmp_path)
    for k in range(len(ids)):
        assert np.array_equal(back.extras["rows"][k], ids.extras["rows"][k])
        assert int(back.extras["count"][k]) == 7 + k


def test_build_is_atomic(toy_body, tmp_path):
    """Bad arguments touch nothing; a failure half-way leaves the previous build intact and
    no staging folder behind."""
    from conftest import make_toy_inputs
    from h4d.data.build import BuildConfig, build_dataset

    inputs = make_toy_inputs(toy_body)
    out = tmp_path / "open4d"
    config = BuildConfig(n_points=64, n_val=5, eval_counts={"test": 4, "test_id": 4, "novel": None})
    build_dataset(inputs, out, config)
    before = {p.name: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    with pytest.raises(InputError, match="positive integer"):
        build_dataset(inputs, out, BuildConfig(n_points=-1))
    broken = make_toy_inputs(toy_body)

    def fail(*args, **kwargs):
        raise RuntimeError("interrupted")

    broken.pose_offsets_fn = fail  # fails while rendering the stored points, after the first files
    with pytest.raises(RuntimeError, match="interrupted"):
        build_dataset(broken, out, config)
    after = {p.name: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["open4d"]


def test_a_folder_that_no_longer_matches_its_manifest_is_refused(toy_dataset, toy_body, tmp_path):
    import shutil

    from h4d.data.dataset import Open4DDataset
    from h4d.errors import InputError
    from conftest import toy_pose_offsets

    root, _, _ = toy_dataset
    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    Open4DDataset(copy, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)  # intact: fine
    windows = copy / "windows.npz"
    data = dict(np.load(windows))
    data["val"] = data["val"][:-1]  # another build's windows
    np.savez(windows, **data)
    with pytest.raises(InputError, match="windows.npz"):
        Open4DDataset(copy, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    shutil.copytree(root, tmp_path / "cut")
    points = tmp_path / "cut" / "points" / "test.npy"
    points.write_bytes(points.read_bytes()[:-100])  # truncated
    with pytest.raises(InputError, match="bytes"):
        Open4DDataset(tmp_path / "cut", "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)


@pytest.mark.shared_data
def test_a_build_made_by_another_import_is_not_reused(shared_data_root, tmp_path):
    """The manifest's source records the motion import's version: `h4d run` rebuilds a folder
    that an older import made from the same files (and it is another dataset for --resume)."""
    from h4d.body.model import BodyModel
    from h4d.cli.run import _same_source
    from h4d.data.build import BuildConfig
    from h4d.data.sources import source_description
    from h4d.data.store import FORMAT_VERSION
    from h4d.motion.clips import IMPORT_VERSION

    source = source_description(shared_data_root)
    assert source["motion_import"] == IMPORT_VERSION
    manifest = {
        "format_version": FORMAT_VERSION,
        "body": {"fingerprint": BodyModel.load("open-smpl").fingerprint},
        "points": {"per_frame": BuildConfig().n_points},
        "source": source,
    }
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(manifest))
    assert _same_source(path, shared_data_root)
    for older in (
        {k: v for k, v in source.items() if k != "motion_import"},
        {**source, "motion_import": IMPORT_VERSION - 1},
    ):
        path.write_text(json.dumps({**manifest, "source": older}))
        assert not _same_source(path, shared_data_root)


def test_only_a_dataset_or_an_empty_folder_is_replaced(toy_body, tmp_path):
    """A user's folder given as --out is never deleted (unless forced); an earlier build is replaced."""
    from conftest import make_toy_inputs
    from h4d.cli.main import main
    from h4d.data.build import BuildConfig, build_dataset

    inputs = make_toy_inputs(toy_body)
    config = BuildConfig(n_points=32, n_val=3, eval_counts={"test": 2, "test_id": 2, "novel": None})
    mine = tmp_path / "mine"
    (mine / "sub").mkdir(parents=True)
    (mine / "thesis.tex").write_text("months of work")
    (mine / "sub" / "data.csv").write_text("1,2")
    (mine / "manifest.json").write_text('{"name": "my project"}')  # a manifest, but not h4d's
    before = sorted(p.relative_to(mine) for p in mine.rglob("*"))
    with pytest.raises(InputError, match="not an h4d dataset"):
        build_dataset(inputs, mine, config)
    assert main(["data", "build", "--embedded", "--body", "open-smpl-lite", "--points", "8", "--out", str(mine)]) == 2
    assert sorted(p.relative_to(mine) for p in mine.rglob("*")) == before
    assert (mine / "thesis.tex").read_text() == "months of work"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no staging folder either
    empty = tmp_path / "empty"
    empty.mkdir()
    build_dataset(inputs, empty, config)  # an empty folder is fine
    build_dataset(inputs, empty, config)  # and so is replacing an earlier build
    assert (empty / "manifest.json").is_file()
    build_dataset(inputs, mine, config, force=True)  # asked for: replaced
    assert not (mine / "thesis.tex").exists() and (mine / "manifest.json").is_file()
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        build_dataset(inputs, a_file, config)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda m: m["points"].__setitem__("per_frame", 512), "points.per_frame is 512, points/test.npy stores 256"),
        (lambda m: m["counts"]["windows"].__setitem__("train", 5), "counts.windows.train is 5"),
        (lambda m: m["counts"]["windows"].__setitem__("test", 9), "counts.windows.test is 9"),
        (lambda m: m["eval_sets"]["test"].__setitem__("windows", 2), "eval_sets.test.windows is 2"),
        (lambda m: m.__setitem__("fps", 0), "fps 0 is not a frame rate"),
        (lambda m: m.__setitem__("fps", -30.0), "fps -30.0 is not a frame rate"),
        (lambda m: m.__setitem__("window", 0), "window 0"),
        (lambda m: m["eval_sets"]["test"]["tasks"].__setitem__("recovery", [0, 99]), "tasks.recovery is [0, 99]"),
    ],
)
def test_a_manifest_edited_to_disagree_with_its_files_is_refused(toy_dataset, tmp_path, edit, message):
    import shutil

    root, _, _ = toy_dataset
    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    store.load_manifest(copy)  # intact: fine
    edit(manifest)
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(InputError, match="manifest disagrees") as error:
        store.load_manifest(copy)
    assert message in str(error.value) and "manifest.json" in str(error.value)
