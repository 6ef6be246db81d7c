import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from conftest import make_toy_body_arrays, toy_pose_offsets
from h4d.body.model import BodyModel
from h4d.data import store
from h4d.data.dataset import Open4DDataset
from h4d.errors import InputError


def _ds(root, body, split, **kw):
    return Open4DDataset(root, split, body=body, pose_offsets_fn=toy_pose_offsets, **kw)


def test_item_contents_and_shapes(toy_dataset, toy_body):
    root, inputs, _ = toy_dataset
    ds = _ds(root, toy_body, "train", n_points=128, seed=0)
    item = ds[3]
    V = toy_body.num_vertices
    assert item["points"].shape == (30, 128, 3)
    assert item["poses"].shape == (30, 72) and item["trans"].shape == (30, 3) and item["betas"].shape == (10,)
    for key in ("vertices_naked", "vertices_clothed", "offsets"):
        assert item[key].shape == (30, V, 3), key
    assert item["keypoints"].shape == (30, 45, 3)
    clip, start = store.load_windows(root)["train"][3]
    assert item["clip"] == clip and item["start"] == start and item["clip_name"] == f"c{clip}"
    poses, trans = inputs.clips.window(clip, start, 30)
    assert torch.equal(item["poses"], torch.from_numpy(poses))
    assert inputs.identities.splits[item["identity"]] == "train"
    # canonical offsets include the pose term; the clothed mesh is the body posed with them
    base = torch.from_numpy(inputs.identities.offsets[item["identity"]])
    assert torch.allclose(item["offsets"], toy_pose_offsets(item["identity"], base, item["poses"]), atol=1e-6)
    posed = toy_body(betas=item["betas"][None].expand(30, -1), pose=item["poses"], offsets=item["offsets"])
    assert torch.allclose(item["vertices_clothed"], posed.vertices, atol=1e-5)
    # translation removed: points sit on the clothed mesh, which is centred near the origin
    d = torch.cdist(item["points"], item["vertices_clothed"]).min(-1).values
    assert d.max() < 0.12  # toy cubes are 8 cm wide: any point is within a cube diagonal of a vertex
    assert item["points"].mean((0, 1))[[0, 2]].abs().max() < 1.0  # the world trans is x > 5 m, z = -3 m


def test_deterministic_under_seed_and_epoch(toy_dataset, toy_body):
    root, _, _ = toy_dataset
    a = _ds(root, toy_body, "train", n_points=64, seed=0)
    b = _ds(root, toy_body, "train", n_points=64, seed=0)
    c = _ds(root, toy_body, "train", n_points=64, seed=1)
    assert torch.equal(a[5]["points"], b[5]["points"])
    assert not torch.equal(a[5]["points"], c[5]["points"])
    e0 = a[5]["points"]
    a.set_epoch(1)
    assert not torch.equal(a[5]["points"], e0)
    b.set_epoch(1)
    assert torch.equal(a[5]["points"], b[5]["points"])
    # identities vary over epochs (3 train identities, 20 epochs: all of them show up)
    seen = set()
    for epoch in range(20):
        a.set_epoch(epoch)
        seen.add(a[0]["identity"])
    assert seen == {0, 1, 2}
    v = _ds(root, toy_body, "val", n_points=64)
    p = v[1]["points"]
    v.set_epoch(7)
    assert torch.equal(v[1]["points"], p)  # validation ignores the epoch


def test_eval_split_returns_stored_points(toy_dataset, toy_body):
    root, _, _ = toy_dataset
    ds = _ds(root, toy_body, "test", n_points=256)
    stored = store.load_points(root, "test")
    assert len(ds) == 6
    item = ds[4]
    assert torch.equal(item["points"], torch.from_numpy(stored[4].astype(np.float32)))
    assert item["identity"] == store.load_windows(root)["test"][4, 2]
    with pytest.raises(InputError, match="stored points"):
        _ds(root, toy_body, "test", n_points=1024)


def test_collates_in_a_dataloader(toy_dataset, toy_body):
    root, _, _ = toy_dataset
    dataset = _ds(root, toy_body, "novel", n_points=256)
    batch = next(iter(DataLoader(dataset, batch_size=2)))
    assert batch["points"].shape == (2, 30, 256, 3) and len(batch["clip_name"]) == 2
    for b in range(2):  # the items themselves, in order
        item = dataset[b]
        assert torch.equal(batch["points"][b], item["points"]) and torch.equal(batch["poses"][b], item["poses"])
        assert batch["clip_name"][b] == item["clip_name"]


def test_rejects_wrong_body_and_split(toy_dataset):
    root, _, _ = toy_dataset
    arrays = make_toy_body_arrays(half=0.05)
    with pytest.raises(InputError, match="fingerprint"):
        _ds(root, BodyModel(arrays, name="other"), "train")
    with pytest.raises(InputError, match="unknown split"):
        _ds(root, BodyModel(make_toy_body_arrays(), name="toy"), "training")
    with pytest.raises(InputError, match="manifest.json"):
        _ds(root / "nope", BodyModel(make_toy_body_arrays(), name="toy"), "train")


def test_sampled_points_carry_their_parts_and_template_positions(toy_dataset, toy_body):
    from h4d.data.dataset import collate

    root, _, _ = toy_dataset
    ds = _ds(root, toy_body, "train", n_points=128)
    item = ds[0]
    parts, canonical = item["point_parts"], item["point_canonical"]
    assert parts.shape == (30, 128) and parts.dtype == torch.long and canonical.shape == (30, 128, 3)
    # a toy part is a rigid cube around its joint and the clothing offsets are millimetres:
    # each point lies within its part's cube, posed, and its canonical position in the template's
    centres = toy_body.v_template.reshape(24, 8, 3).mean(1)
    assert ((canonical - centres[parts]).abs().max(-1).values <= 0.04 + 1e-5).all()
    posed = item["vertices_naked"].reshape(30, 24, 8, 3).mean(2)  # (T, 24, 3) cube centres
    assert (item["points"] - posed.gather(1, parts[..., None].expand(-1, -1, 3))).norm(dim=-1).max() < 0.12
    batch = collate([ds[0], ds[1]])
    assert batch.point_parts.shape == (2, 30, 128) and batch.point_canonical.shape == (2, 30, 128, 3)
    stored = collate([_ds(root, toy_body, "test", n_points=256)[i] for i in range(2)])
    assert stored.point_parts is None and stored.point_canonical is None
