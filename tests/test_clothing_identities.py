"""Identities: determinism, split assets, file round trip and bad files."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.body.model import BodyModel
from h4d.clothing import assets as A
from h4d.clothing.identities import choose_outfit, make_identities, split_catalogue
from h4d.errors import InputError


@pytest.fixture(scope="module")
def body():
    return BodyModel.load("open-smpl")


@pytest.fixture(scope="module")
def procedural_ids(body):
    return make_identities(seed=0, n=4, n_train=2, data_root=None, body=body, progress=False)


def test_procedural_identities_are_deterministic(body, procedural_ids):
    again = make_identities(seed=0, n=4, n_train=2, data_root=None, body=body, progress=False)
    for a, b in zip(procedural_ids, again):
        assert a.id == b.id and a.outfit == b.outfit
        assert np.array_equal(a.betas, b.betas) and np.array_equal(a.offsets, b.offsets)
        assert np.array_equal(a.pose_basis.wrinkle, b.pose_basis.wrinkle)
    other = make_identities(seed=1, n=2, n_train=2, data_root=None, body=body, progress=False)
    assert not np.array_equal(other[0].betas, procedural_ids[0].betas)


def test_identity_fields(procedural_ids, body):
    assert [x.split for x in procedural_ids] == ["train", "train", "test", "test"]
    assert [x.id for x in procedural_ids] == ["train_00", "train_01", "test_00", "test_01"]
    for x in procedural_ids:
        assert x.betas.shape == (10,) and x.betas.dtype == np.float32
        assert x.offsets.shape == (body.num_vertices, 3) and x.offsets.dtype == np.float32
        assert x.source == "procedural" and 0.15 < x.covered.mean() < 0.8
        assert np.all(x.offsets[~x.covered] == 0)
        out = x.offsets_for(torch.zeros(2, 72))
        assert torch.equal(out[0], torch.as_tensor(x.offsets))
    # test betas come from a different stream than the train ones (same seed)
    train_betas = make_identities(seed=0, n=4, n_train=4, data_root=None, body=body, progress=False)
    assert not np.array_equal(train_betas[2].betas, procedural_ids[2].betas)
    assert np.array_equal(train_betas[0].betas, procedural_ids[0].betas)


@pytest.mark.parametrize("source", ["makehuman", "procedural"])
def test_split_assets_are_respected(source):
    held_suits = A.HELD_OUT_SUITS if source == "makehuman" else A.PROC_HELD_OUT_SUITS
    held_hair = A.HELD_OUT_HAIR if source == "makehuman" else A.PROC_HELD_OUT_HAIR
    rng = np.random.default_rng(0)
    seen = {"train": set(), "test": set()}
    for i in range(400):
        split = "train" if i % 2 else "test"
        o = choose_outfit(rng, split, source, feminine=bool(i % 3))
        if split == "test":
            assert o.suit in held_suits and o.hair in held_hair
        else:
            assert o.suit not in held_suits and o.hair not in held_hair
        seen[split] |= {o.suit, o.hair}
    assert seen["test"] == set(held_suits) | set(held_hair)  # every held-out asset gets used
    train_catalogue = set()
    for feminine in (False, True):
        suits, hair = split_catalogue("train", source, feminine)
        train_catalogue |= set(suits) | set(hair)
    assert seen["train"] == train_catalogue and len(train_catalogue) >= 6
    if source == "makehuman":
        suits, _ = split_catalogue("train", source, feminine=True)
        assert all(s.startswith("female_") for s in suits)


def test_makehuman_identities(shared_data_root, body):
    ids = make_identities(seed=0, n=3, n_train=2, data_root=shared_data_root, body=body, progress=False)
    assert all(x.source == "makehuman" for x in ids)
    train, test = ids[:2], ids[2]
    assert test.suit in A.HELD_OUT_SUITS and test.hair in A.HELD_OUT_HAIR
    for x in train:
        assert x.suit not in A.HELD_OUT_SUITS and x.hair not in A.HELD_OUT_HAIR
    seg = body.segmentation.numpy()
    for x in ids:
        d = np.linalg.norm(x.offsets, axis=1)
        v = body.shaped(torch.as_tensor(x.betas)[None])[0].numpy()
        wrist_x = body.rest_joints(torch.as_tensor(x.betas)[None])[0, 20, 0].item()
        hands = np.isin(seg, (22, 23)) & (np.abs(v[:, 0]) > wrist_x + 0.05)  # palms and fingers (T-pose)
        assert hands.sum() > 1000 and np.all(d[hands] == 0)
        assert x.covered[np.isin(seg, (1, 2, 9))].mean() > 0.8  # chest and thighs dressed (crop tops exist)
        assert d.max() < 0.12
    again = make_identities(seed=0, n=1, n_train=1, data_root=shared_data_root, body=body, progress=False)
    assert np.array_equal(again[0].offsets, ids[0].offsets)


@pytest.mark.shared_data
def test_suits_follow_the_gender_read_from_betas(shared_data_root, body):
    from h4d.body.makehuman import MakehumanBody
    from h4d.clothing.gender import SHAPE_BASIS_KEY, feminine_score, shape_basis_key

    assert shape_basis_key(MakehumanBody.load("open-smpl").shapedirs) == SHAPE_BASIS_KEY
    rng = np.random.default_rng([0, 0])
    scores = [feminine_score(rng.standard_normal(10)) for _ in range(200)]
    assert 0.3 < np.mean(np.array(scores) > 0) < 0.7  # both genders occur under beta ~ N(0, I)
    ids = make_identities(seed=0, n=2, n_train=2, data_root=shared_data_root, body=body, progress=False)
    for x in ids:
        assert x.suit.startswith("female_") == (feminine_score(x.betas) > 0)
        assert x.hair in (A.MH_HAIR_FEMALE if feminine_score(x.betas) > 0 else A.MH_HAIR_MALE)


@pytest.mark.anny
@pytest.mark.slow
def test_gender_direction_on_fresh_anny_bodies():
    """Re-derive: T-posed anny adults (a seed the direction was not fitted on) projected onto
    the companion's shapedirs; the score's sign must match anny's gender phenotype."""
    pytest.importorskip("anny")
    from h4d.body import anny_source
    from h4d.body.build import tposed_samples
    from h4d.body.makehuman import MakehumanBody
    from h4d.clothing.gender import feminine_score

    model = anny_source.load_anny("makehuman")
    phen = anny_source.sample_adult_phenotypes(model, 20, seed=7)
    samples = tposed_samples(model, phen, chunk=20, main_component=False)
    mh = MakehumanBody.load("open-smpl")
    dirs = mh.shapedirs.reshape(-1, 10)
    betas = np.linalg.lstsq(dirs, (samples.vertices - mh.v_template[None]).reshape(20, -1).T, rcond=None)[0].T
    female = phen["gender"].numpy() > 0.5
    predicted = np.array([feminine_score(b) > 0 for b in betas])
    assert np.mean(predicted == female) >= 0.85


def test_explicit_missing_data_root_is_an_error(tmp_path, body):
    with pytest.raises(InputError, match="no makehuman"):
        make_identities(n=1, n_train=1, data_root=tmp_path / "nowhere", body=body, progress=False)
