"""Procedural garments on the body's segmentation: where they cover and how thick."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.body.model import BodyModel
from h4d.clothing.procedural import ProceduralGarment as G
from h4d.clothing.procedural import procedural_offsets
from h4d.errors import InputError


@pytest.fixture(scope="module")
def body_arrays():
    body = BodyModel.load("open-smpl")
    with torch.no_grad():
        v = body.shaped(torch.zeros(1, 10))[0].double().numpy()
        j = body.rest_joints(torch.zeros(1, 10))[0].double().numpy()
    return v, body.faces.numpy(), body.segmentation.numpy(), j


def parts(seg, *ids):
    return np.isin(seg, ids)


def test_shirt_and_trousers_cover_their_parts_only(body_arrays):
    v, f, seg, j = body_arrays
    off, cov = procedural_offsets(v, f, seg, j, [G("shirt", 0.01, 0.02), G("trousers", 0.008, 0.03)])
    d = np.linalg.norm(off, axis=1)
    assert cov[parts(seg, 3, 6, 9)].mean() > 0.97  # torso
    assert cov[parts(seg, 1, 2, 4, 5)].mean() > 0.97  # legs
    assert np.all(d[parts(seg, 15, 20, 21, 22, 23, 10, 11)] == 0)  # head, hands, toes bare
    # short sleeves: upper arm covered, most of the forearm bare
    assert cov[parts(seg, 16, 17)].mean() > 0.9 and cov[parts(seg, 18, 19)].mean() < 0.3
    # thickness at least the cloth thickness inside the covered region, looser near the hems
    inner = cov & parts(seg, 6)
    assert np.median(d[inner]) == pytest.approx(0.01 + 0.01 * 0.5, abs=0.006)
    shin = cov & parts(seg, 4, 5)
    thigh = cov & parts(seg, 1, 2)
    assert np.median(d[shin]) > np.median(d[thigh])
    assert d.max() < 0.01 + 0.03 + 0.01


def test_hair_covers_scalp_not_face(body_arrays):
    v, f, seg, j = body_arrays
    off, cov = procedural_offsets(v, f, seg, j, [G("hair", 0.015, 0.02)])
    head = parts(seg, 15)
    top = head & (v[:, 1] > j[15, 1] + 0.12)
    face = head & (v[:, 2] > j[15, 2] + 0.06) & (v[:, 1] < j[15, 1] + 0.03)
    assert cov[top].all() and not cov[face].any()
    assert not cov[~head & ~parts(seg, 12)].any()


def test_skirt_flares_and_shoes(body_arrays):
    v, f, seg, j = body_arrays
    off, cov = procedural_offsets(v, f, seg, j, [G("skirt", 0.006, 0.08, 0.7), G("shoes", 0.012, 0.0)])
    d = np.linalg.norm(off, axis=1)
    legs = cov & parts(seg, 1, 2, 4, 5)
    high = legs & (v[:, 1] < j[0, 1]) & (v[:, 1] > j[0, 1] - 0.1)
    low = legs & (v[:, 1] < j[0, 1] - 0.22) & (v[:, 1] > j[0, 1] - 0.3)  # above the hem taper
    assert np.median(d[low]) > np.median(d[high]) + 0.02
    feet = parts(seg, 7, 8, 10, 11) & (v[:, 1] < j[7, 1])
    assert cov[feet].mean() > 0.9


def test_unknown_kind_and_bad_shapes(body_arrays):
    v, f, seg, j = body_arrays
    with pytest.raises(InputError, match="unknown procedural garment"):
        procedural_offsets(v, f, seg, j, [G("cape")])
    with pytest.raises(InputError, match="rest_joints"):
        procedural_offsets(v, f, seg, j[:10], [G("shirt")])
