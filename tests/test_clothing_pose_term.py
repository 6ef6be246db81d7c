"""The pose-dependent clothing term: zero at rest, deterministic, driven by clothing joints only."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.body.model import BodyModel
from h4d.clothing.pose_term import SAG_SNUG, WRINKLE_JOINTS, build_pose_basis, pose_offsets
from h4d.clothing.procedural import ProceduralGarment, procedural_offsets
from h4d.errors import InputError


@pytest.fixture(scope="module")
def dressed():
    body = BodyModel.load("open-smpl")
    betas = torch.zeros(1, 10)
    with torch.no_grad():
        v = body.shaped(betas)[0].double().numpy()
        joints = body.rest_joints(betas)[0].double().numpy()
    seg = body.segmentation.numpy()
    garments = [ProceduralGarment("longshirt", 0.01, 0.03), ProceduralGarment("trousers", 0.008, 0.04)]
    offsets, covered = procedural_offsets(v, body.faces.numpy(), seg, joints, garments)
    basis = build_pose_basis(offsets, v, joints, seg, body.weights.numpy())
    return body, torch.as_tensor(offsets), covered, basis, seg


def pose_with(**joints) -> torch.Tensor:
    pose = torch.zeros(1, 72)
    for j, aa in joints.items():
        k = int(j[1:])
        pose[0, 3 * k : 3 * k + 3] = torch.tensor(aa)
    return pose


def test_rest_pose_gives_the_canonical_offsets_exactly(dressed):
    _, offsets, _, basis, _ = dressed
    out = pose_offsets(offsets, torch.zeros(4, 72), basis)
    assert out.shape == (4, offsets.shape[0], 3)
    assert torch.equal(out, offsets.expand(4, -1, -1))


def test_deterministic_and_varies_with_pose(dressed):
    _, offsets, covered, basis, seg = dressed
    poses = torch.randn(30, 72, generator=torch.Generator().manual_seed(0)) * 0.4
    a = pose_offsets(offsets, poses, basis)
    b = pose_offsets(offsets, poses.clone(), basis)
    assert torch.equal(a, b)
    delta = (a - offsets).norm(dim=-1)  # (T, V)
    assert delta[:, covered].max() > 0.005  # clothing moves by millimetres to centimetres
    assert (a[1:] - a[:-1]).abs().max() > 1e-3  # and differs from frame to frame
    # bare skin stays bare in every pose
    assert torch.all(a[:, ~torch.as_tensor(covered)] == 0)


def test_elbow_wrinkles_grow_with_flexion(dressed):
    _, offsets, _, basis, seg = dressed
    forearm = torch.as_tensor(np.isin(seg, (18,)))  # left forearm, under a long sleeve
    mags = []
    for angle in (0.3, 0.8, 1.5):
        out = pose_offsets(offsets, pose_with(j18=(0.0, -angle, 0.0)), basis)[0]
        mags.append((out - offsets)[forearm].norm(dim=-1).max().item())
    assert 0 < mags[0] < mags[1] < mags[2]
    # wrinkles stay bounded by the cloth thickness scale
    assert mags[2] < 0.02
    # the right arm does not wrinkle from the left elbow
    right = torch.as_tensor(np.isin(seg, (19, 21)))
    out = pose_offsets(offsets, pose_with(j18=(0.0, -1.5, 0.0)), basis)[0]
    assert torch.all(out[right] == offsets[right])


def test_only_clothing_joints_drive_it(dressed):
    _, offsets, _, basis, _ = dressed
    base = pose_with(j1=(-0.5, 0, 0), j16=(0, 0, -1.0))
    ref = pose_offsets(offsets, base, basis)
    other = base.clone()
    other[0, 0:3] = torch.tensor([0.3, 1.0, -0.2])  # global orientation
    other[0, 3 * 20 : 3 * 20 + 3] = torch.tensor([0.5, 0.5, 0.5])  # left wrist
    other[0, 3 * 15 : 3 * 15 + 3] = torch.tensor([0.4, 0.0, 0.0])  # head
    assert torch.equal(pose_offsets(offsets, other, basis), ref)


def test_loose_cloth_sags_snug_cloth_does_not(dressed):
    body, _, _, _, seg = dressed
    with torch.no_grad():
        v = body.shaped(torch.zeros(1, 10))[0].double().numpy()
        joints = body.rest_joints(torch.zeros(1, 10))[0].double().numpy()
    # snug at the chest, loose towards the hem and the cuffs
    offsets, _ = procedural_offsets(v, body.faces.numpy(), seg, joints, [ProceduralGarment("longshirt", 0.004, 0.03)])
    basis = build_pose_basis(offsets, v, joints, seg, body.weights.numpy())
    offsets = torch.as_tensor(offsets)
    thickness = offsets.norm(dim=-1)
    # bend the spine forward: no wrinkle joint moves, so only the sag acts
    out = pose_offsets(offsets, pose_with(j3=(0.8, 0.0, 0.0)), basis)[0]
    delta = (out - offsets).norm(dim=-1)
    loose = thickness > 0.015
    snug = (thickness > 0) & (thickness < SAG_SNUG - 5e-4)
    assert loose.sum() > 100 and snug.sum() > 100
    assert delta[loose].max() > 0.003
    assert torch.all(delta[snug] < 1e-6)
    # the sag never exceeds the looseness: cloth stays outside the skin
    assert torch.all(delta <= torch.clamp(thickness - SAG_SNUG, min=0) * 1.001 + 1e-6)


def test_bad_inputs(dressed):
    _, offsets, _, basis, _ = dressed
    with pytest.raises(InputError, match=r"\(T, 72\)"):
        pose_offsets(offsets, torch.zeros(3, 69), basis)
    with pytest.raises(InputError, match="no frames"):
        pose_offsets(offsets, torch.zeros(0, 72), basis)
    with pytest.raises(InputError, match="NaN"):
        pose_offsets(offsets, torch.full((2, 72), float("nan")), basis)
    with pytest.raises(InputError, match="vertices"):
        pose_offsets(offsets[:100], torch.zeros(2, 72), basis)
    with pytest.raises(InputError, match="rest_joints"):
        build_pose_basis(
            offsets.numpy(),
            np.zeros((offsets.shape[0], 3)),
            np.zeros((23, 3)),
            np.zeros(offsets.shape[0], int),
            np.zeros((offsets.shape[0], 24)),
        )


def test_wrinkle_joints_are_clothing_joints():
    from h4d.body.joints import CLOTHING_JOINTS

    assert set(WRINKLE_JOINTS) <= set(CLOTHING_JOINTS)


def test_the_manifest_name_resolves_to_the_function():
    """The name a dataset manifest records is the dotted path of the function that made it."""
    import importlib

    from h4d.clothing.pose_term import POSE_TERM_NAME, pose_offsets

    module, name = POSE_TERM_NAME.rsplit(".", 1)
    assert getattr(importlib.import_module(module), name) is pose_offsets
