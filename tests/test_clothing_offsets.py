"""Dressed body -> canonical offsets: coverage, magnitude, zeros on bare skin."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from h4d.clothing.offsets import GarmentMesh, garment_offsets
from h4d.errors import InputError


def sphere(radius: float, subdivisions: int = 4):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices), np.asarray(m.faces)


def cap(radius: float, min_y: float):
    """The part of a sphere above height min_y (an open garment surface)."""
    v, f = sphere(radius)
    keep = (v[f][:, :, 1] > min_y).all(axis=1)
    return v, f[keep]


def test_cap_over_sphere_gives_its_gap_and_zero_elsewhere():
    body_v, body_f = sphere(0.3)
    garment = GarmentMesh("cap", "hat", *cap(0.32, 0.0))
    field = garment_offsets(body_v, body_f, [garment])
    y = body_v[:, 1]
    top = y > 0.08
    bottom = y < -0.03
    assert field.covered[top].all() and not field.covered[bottom].any()
    assert np.all(field.offsets[bottom] == 0.0) and np.all(field.garment[bottom] == -1)
    d = np.linalg.norm(field.offsets[top], axis=1)
    np.testing.assert_allclose(d, 0.02, atol=0.002)
    # along the outward normal (radial for a sphere)
    cos = np.einsum("vc,vc->v", field.offsets[top], body_v[top]) / (d * 0.3)
    assert cos.min() > 0.99
    assert field.offsets.dtype == np.float32


def test_first_layer_only_and_layers_merge():
    body_v, body_f = sphere(0.3)
    near = GarmentMesh("shirt", "suit", *cap(0.31, -0.5))
    over = GarmentMesh("jacket", "suit", *cap(0.32, -0.5))  # within layer_gap: one layer, outermost wins
    far = GarmentMesh("far", "suit", *cap(0.40, -0.5))  # beyond the layer: ignored
    d = np.linalg.norm(garment_offsets(body_v, body_f, [near, over, far]).offsets, axis=1)
    top = body_v[:, 1] > 0.0
    np.testing.assert_allclose(d[top], 0.02, atol=0.002)
    d_far = np.linalg.norm(garment_offsets(body_v, body_f, [far]).offsets, axis=1)
    np.testing.assert_allclose(d_far[top], 0.10, atol=0.003)


def test_garment_inside_skin_still_adds_min_thickness():
    body_v, body_f = sphere(0.3)
    inner = GarmentMesh("inner", "suit", *cap(0.295, 0.0))
    field = garment_offsets(body_v, body_f, [inner], min_thickness=0.002)
    top = body_v[:, 1] > 0.08
    np.testing.assert_allclose(np.linalg.norm(field.offsets[top], axis=1), 0.002, atol=1e-4)


def test_no_garments_and_bad_input():
    body_v, body_f = sphere(0.3, 2)
    field = garment_offsets(body_v, body_f, [])
    assert not field.covered.any() and np.all(field.offsets == 0)
    bad = body_v.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        garment_offsets(bad, body_f, [])
    with pytest.raises(InputError, match=r"\(V, 3\)"):
        garment_offsets(body_v[:, :2], body_f, [])
    with pytest.raises(InputError, match="outside"):
        garment_offsets(body_v, body_f + len(body_v), [])
    with pytest.raises(InputError, match="garment 'g'"):
        garment_offsets(body_v, body_f, [GarmentMesh("g", "suit", body_v, body_f[:, :2])])


@pytest.mark.shared_data
def test_suit_offsets_on_open_smpl(shared_data_root):
    import torch

    from h4d.body.makehuman import MakehumanBody
    from h4d.body.model import BodyModel
    from h4d.clothing.mhclo import fit_proxy, load_proxy

    body = BodyModel.load("open-smpl")
    mh = MakehumanBody.load("open-smpl")
    v = body.shaped(torch.zeros(1, 10))[0].double().numpy()
    mv = mh.shaped(np.zeros(10))
    p = load_proxy(shared_data_root / "makehuman/clothes/male_casualsuit06/male_casualsuit06.mhclo")
    field = garment_offsets(v, body.faces.numpy(), [GarmentMesh(p.name, "suit", fit_proxy(p, mv), p.faces)])
    seg = body.segmentation.numpy()
    d = np.linalg.norm(field.offsets, axis=1)
    wrist_x = body.rest_joints(torch.zeros(1, 10))[0, 20, 0].item()
    face = (seg == 15) & (v[:, 2] > body.rest_joints(torch.zeros(1, 10))[0, 15, 2].item() + 0.03)
    hands = np.isin(seg, (22, 23)) & (np.abs(v[:, 0]) > wrist_x + 0.05)
    hands_head = face | hands  # face, palms and fingers: bare with a suit (no hair here)
    assert hands_head.sum() > 1000
    assert np.all(d[hands_head] == 0.0)
    torso = np.isin(seg, (3, 6))  # spine1/2: belly and chest under the shirt
    assert field.covered[torso].mean() > 0.95
    assert 0.003 < np.median(d[torso]) < 0.03
    assert d.max() < 0.08  # a clean field without spikes
