"""The skinned glTF export, reloaded with pygltflib and skinned by the glTF rules written out
here (node TRS hierarchy, inverse bind matrices, JOINTS_n / WEIGHTS_n, morph targets): frame
count, joint count and every vertex against the body model within 1e-4 m."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.body.joints import SMPL_JOINT_NAMES
from h4d.body.lbs import batch_rigid_transform
from h4d.body.model import BodyModel
from h4d.body.rotations import axis_angle_to_matrix
from h4d.errors import InputError
from h4d.viz.gltf_skinned import rest_space_offsets, write_glb_skinned

pygltflib = pytest.importorskip("pygltflib")


def read_accessor(gltf, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc.componentType]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    data = np.frombuffer(blob, dtype, acc.count * width, view.byteOffset + (acc.byteOffset or 0))
    return data.reshape(acc.count, width) if width > 1 else data


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def play(path) -> tuple[np.ndarray, int]:
    """Every frame's skinned vertices (T, V, 3) as a glTF viewer computes them, and the joint count."""
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()
    prim = gltf.meshes[0].primitives[0]
    base = read_accessor(gltf, blob, prim.attributes.POSITION).astype(np.float64)
    targets = [
        read_accessor(gltf, blob, t["POSITION"] if isinstance(t, dict) else t.POSITION) for t in (prim.targets or [])
    ]
    sets = [
        (
            read_accessor(gltf, blob, getattr(prim.attributes, f"JOINTS_{k}")),
            read_accessor(gltf, blob, getattr(prim.attributes, f"WEIGHTS_{k}")),
        )
        for k in range(2)
        if getattr(prim.attributes, f"JOINTS_{k}", None) is not None
    ]
    skin = gltf.skins[0]
    inverse_bind = read_accessor(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    anim = gltf.animations[0]
    tracks = {}
    for ch in anim.channels:
        sampler = anim.samplers[ch.sampler]
        tracks[(ch.target.node, ch.target.path)] = read_accessor(gltf, blob, sampler.output)
    times = read_accessor(gltf, blob, anim.samplers[0].input)
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    frames = []
    for t in range(len(times)):
        world = {}
        for node in skin.joints:  # parents come first
            n = gltf.nodes[node]
            local = np.eye(4)
            rot = tracks.get((node, "rotation"))
            local[:3, :3] = quat_to_matrix(rot[t]) if rot is not None else np.eye(3)
            tr = tracks.get((node, "translation"))
            local[:3, 3] = tr[t] if tr is not None else n.translation
            world[node] = world[parent[node]] @ local if node in parent and parent[node] in world else local
        matrices = np.stack([world[node] @ inverse_bind[k] for k, node in enumerate(skin.joints)])
        rest = base.copy()
        if targets:
            weights = tracks[(0, "weights")].reshape(len(times), -1)[t]
            rest += sum(w * d for w, d in zip(weights, targets) if w)
        out = np.zeros_like(rest)
        homogeneous = np.concatenate([rest, np.ones((len(rest), 1))], 1)
        for joints, weights in sets:
            for c in range(4):
                out += weights[:, c : c + 1] * np.einsum("vab,vb->va", matrices[joints[:, c]], homogeneous)[:, :3]
        frames.append(out)
    return np.stack(frames), len(skin.joints)


def body_sequence(frames: int = 6, seed: int = 0):
    body = BodyModel.load("open-smpl")
    gen = torch.Generator().manual_seed(seed)
    betas = torch.randn(1, body.num_betas, generator=gen)
    poses = torch.randn(frames, 72, generator=gen) * 0.4
    trans = torch.randn(frames, 3, generator=gen) * 0.5
    offsets = torch.randn(frames, body.num_vertices, 3, generator=gen) * 0.01
    with torch.no_grad():
        naked = body(betas.expand(frames, -1), poses, trans).vertices.numpy()
        clothed = body(betas.expand(frames, -1), poses, trans, offsets).vertices.numpy()
        rotations = axis_angle_to_matrix(poses.reshape(frames, 24, 3))
        joints = body.rest_joints(betas)
        _, transforms = batch_rigid_transform(rotations, joints.expand(frames, -1, -1), body.parents)
    return (
        body,
        betas,
        rotations.numpy(),
        trans.numpy(),
        naked,
        clothed,
        offsets.numpy(),
        joints[0].numpy(),
        transforms.numpy(),
    )


def test_a_skinned_export_plays_back_the_body_model(tmp_path):
    body, betas, rotations, trans, naked, clothed, offsets, joints, transforms = body_sequence()
    common = dict(
        rest_vertices=body.shaped(betas)[0].numpy(),
        faces=body.faces.numpy(),
        weights=body.weights.numpy(),
        parents=list(body.parents),
        rest_joints=joints,
        rotations=rotations,
        trans=trans,
        fps=30.0,
        joint_names=list(SMPL_JOINT_NAMES),
    )
    played, joint_count = play(write_glb_skinned(tmp_path / "naked.glb", **common))
    assert played.shape == naked.shape and joint_count == 24
    assert np.abs(played - naked).max() < 1e-4
    # clothing: rest-space offsets recovered from the posed ones, as the export command does
    recovered = rest_space_offsets(clothed - naked, body.weights.numpy(), transforms)
    np.testing.assert_allclose(recovered, offsets, atol=1e-5)
    played, _ = play(write_glb_skinned(tmp_path / "clothed.glb", rest_offsets=recovered, **common))
    assert np.abs(played - clothed).max() < 1e-4
    # a wrong skeleton would not play back: swapping two joints' rotations moves the body
    swapped = rotations.copy()
    swapped[:, [18, 19]] = swapped[:, [19, 18]]
    wrong, _ = play(write_glb_skinned(tmp_path / "wrong.glb", **{**common, "rotations": swapped}))
    assert np.abs(wrong - naked).max() > 0.01


def test_export_command_writes_skinned_glb(tmp_path):
    from h4d.cli.main import main

    body, betas, rotations, trans, naked, clothed, *_ = body_sequence(frames=4, seed=1)
    from h4d.body.rotations import matrix_to_axis_angle

    poses = matrix_to_axis_angle(torch.as_tensor(rotations)).reshape(4, 72).numpy()
    np.savez(
        tmp_path / "result.npz",
        vertices_clothed=clothed,
        vertices_naked=naked,
        faces=body.faces.numpy(),
        poses=poses,
        betas=np.repeat(betas.numpy(), 4, 0),
        translation=trans,
    )
    assert (
        main(["export", str(tmp_path / "result.npz"), "--format", "glb", "--skinned", "-o", str(tmp_path / "glb")]) == 0
    )
    for name, truth in (("naked_skinned.glb", naked), ("clothed_skinned.glb", clothed)):
        played, joints = play(tmp_path / "glb" / name)
        assert joints == 24 and len(played) == 4
        assert np.abs(played - truth).max() < 1e-4, name


def test_bad_skinning_inputs_are_clear_errors(tmp_path):
    body, betas, rotations, trans, *_, joints, _ = body_sequence(frames=2)
    kwargs = dict(
        rest_vertices=body.shaped(betas)[0].numpy(),
        faces=body.faces.numpy(),
        weights=body.weights.numpy(),
        parents=list(body.parents),
        rest_joints=joints,
        rotations=rotations,
        trans=trans,
    )
    with pytest.raises(InputError, match="rotations must be"):
        write_glb_skinned(tmp_path / "x.glb", **{**kwargs, "rotations": rotations[:, :10]})
    with pytest.raises(InputError, match="parents"):
        write_glb_skinned(tmp_path / "x.glb", **{**kwargs, "parents": [0] + list(body.parents)[1:]})
    bad = trans.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        write_glb_skinned(tmp_path / "x.glb", **{**kwargs, "trans": bad})
    assert not (tmp_path / "x.glb").exists()
