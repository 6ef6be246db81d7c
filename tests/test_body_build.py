"""The shipped open-smpl against anny itself (needs the `build` extra: anny).

Reference: anny's own kinematics ('world-orient' forward kinematics over its 104-bone rig)
and anny's own skinning with its original 9-bone-per-vertex weights, applied to the
T-posed anny body of a phenotype that was not among the build's samples.
"""

import numpy as np
import pytest
import torch

anny = pytest.importorskip("anny", reason="the anny package (pip install '.[build]') is needed for build checks")

from h4d.body import anny_source as A  # noqa: E402
from h4d.body.files import load_body_arrays  # noqa: E402
from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS  # noqa: E402
from h4d.body.lbs import axis_angle_to_matrix  # noqa: E402
from h4d.body.model import BodyModel  # noqa: E402

pytestmark = pytest.mark.anny
C = torch.as_tensor(A.ANNY_TO_SMPL)


@pytest.fixture(scope="module")
def held_out():
    """Two anny bodies (phenotype seed 123; the build used seed 0), T-posed."""
    model = A.load_anny()
    phen = A.sample_adult_phenotypes(model, 2, seed=123)
    rest = A.rest_bodies(model, phen)
    deltas = A.tpose_world_deltas(model, rest.rest_bone_poses)
    tposed = A.pose_anny(model, rest, deltas, phen)
    return model, tposed


def to_body_vertices(model, anny_vertices: torch.Tensor, arrays) -> np.ndarray:
    """anny-topology vertices (N, Va, 3), anny frame -> open-smpl vertices (N, V, 3), SMPL frame."""
    full = np.zeros((anny_vertices.shape[0], 19158, 3))
    full[:, model.base_mesh_vertex_indices.numpy()] = (anny_vertices @ C.T).numpy()
    return np.einsum("vk,nvkc->nvc", arrays["mh_barycentric"], full[:, arrays["mh_corner_ids"]])


def anny_joints(model, bone_poses: torch.Tensor) -> np.ndarray:
    ids = [list(model.bone_labels).index(A.SMPL_FROM_ANNY_BONE[n]) for n in SMPL_JOINT_NAMES]
    return (bone_poses[:, ids, :3, 3] @ C.T).numpy()


def test_joint_regressor_reproduces_anny_joints(held_out):
    model, tposed = held_out
    arrays, _ = load_body_arrays("open-smpl")
    verts = to_body_vertices(model, tposed["vertices"], arrays)
    regressed = np.einsum("jv,nvc->njc", arrays["J_regressor"].astype(np.float64), verts)
    err_mm = np.linalg.norm(regressed - anny_joints(model, tposed["bone_poses"]), axis=-1) * 1000
    assert err_mm.mean() < 1.0, err_mm.mean()
    assert err_mm.max() < 2.0, err_mm.max()


def smpl_world_rotations(pose: torch.Tensor) -> torch.Tensor:
    local = axis_angle_to_matrix(pose.reshape(-1, 24, 3))
    world = [local[:, 0]]
    for j in range(1, 24):
        world.append(world[SMPL_PARENTS[j]] @ local[:, j])
    return torch.stack(world, 1)


@pytest.fixture(scope="module")
def full_resolution_body(tmp_path_factory):
    """An undecimated build (anny's 13,348-vertex surface) from 60 phenotypes."""
    from h4d.body.build import BuildConfig, build_open_smpl

    path = tmp_path_factory.mktemp("body") / "open-smpl-full.npz"
    report = build_open_smpl(BuildConfig(num_vertices=0, num_samples=60), path)
    assert report["vertices"] == 13348 and report["watertight"]
    return path


@pytest.mark.parametrize("which,max_mm", [("full", 1.0), ("open-smpl", 2.0)])
def test_posed_body_reproduces_anny(held_out, full_resolution_body, which, max_mm):
    """Same rest body, same pose: our LBS (24 merged joints) vs anny's (104 bones).

    On the full-resolution build the two agree to well under a millimetre; on the
    decimated open-smpl, weights interpolated across its larger triangles blend
    differently from interpolating anny's skinned result, so the bound is 2 mm there."""
    model, tposed = held_out
    source = full_resolution_body if which == "full" else "open-smpl"
    arrays, _ = load_body_arrays(source)
    body = BodyModel.load(source, dtype=torch.float64)
    torch.manual_seed(0)
    pose = torch.randn(2, 72, dtype=torch.float64) * 0.35
    for j in ("left_foot", "right_foot", "left_hand", "right_hand"):
        # SMPL has one joint for anny's five toes / fingers; those are compared at rest
        pose[:, 3 * SMPL_JOINT_NAMES.index(j) : 3 * SMPL_JOINT_NAMES.index(j) + 3] = 0.0

    # ours: the held-out T-posed body as the template
    v_rest = torch.as_tensor(to_body_vertices(model, tposed["vertices"], arrays))
    joints_rest = torch.einsum("jv,nvc->njc", body.J_regressor, v_rest)
    from h4d.body.lbs import batch_rigid_transform, skin_vertices

    ours_j, transforms = batch_rigid_transform(axis_angle_to_matrix(pose.reshape(2, 24, 3)), joints_rest, body.parents)
    ours = skin_vertices(v_rest, body.weights, transforms).numpy()

    # anny: world-orient pose with every bone turned by its SMPL joint's world rotation
    bone_joint = A.bone_to_joint_map(list(model.bone_labels), list(model.bone_parents))
    world = C.T @ smpl_world_rotations(pose)[:, bone_joint] @ C  # (2, NB, 3, 3), anny frame
    rest_poses = tposed["bone_poses"]
    delta = rest_poses.clone()
    delta[..., :3, :3] = world @ rest_poses[..., :3, :3]
    transforms_a, _ = model.get_bone_transforms(delta, rest_poses, pose_parameterization="world-orient")
    theirs_anny = model.get_skinned_vertices(tposed["vertices"], transforms_a)
    theirs = to_body_vertices(model, theirs_anny, arrays)

    err_mm = np.linalg.norm(ours - theirs, axis=-1) * 1000
    assert err_mm.mean() < 0.5, err_mm.mean()
    assert err_mm.max() < max_mm, err_mm.max()
