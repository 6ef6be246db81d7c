"""`h4d body check`: a built body against anny itself (needs the `build` extra).

The reference is anny's own kinematics ('world-orient' forward kinematics over its
104-bone rig) and anny's own skinning with its original 9-bone-per-vertex weights,
applied to T-posed anny bodies of phenotypes that were not among the build's samples.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from h4d.body import anny_source as A
from h4d.body.files import load_body_arrays
from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.body.lbs import batch_rigid_transform, forward_kinematics, skin_vertices
from h4d.body.rotations import axis_angle_to_matrix

ANNY_TO_SMPL = torch.as_tensor(A.ANNY_TO_SMPL)
# SMPL has one joint for anny's five toes (fingers); posing it would rotate all of them
# about one pivot where anny turns each about its own, so the check keeps them at rest.
REST_JOINTS = ("left_foot", "right_foot", "left_hand", "right_hand")


def held_out_bodies(model, n: int = 2, seed: int = 123) -> dict[str, torch.Tensor]:
    """anny forward output for `n` T-posed phenotypes (the build samples seed 0)."""
    phen = A.sample_adult_phenotypes(model, n, seed=seed)
    rest = A.rest_bodies(model, phen)
    return A.pose_anny(model, rest, A.tpose_world_deltas(model, rest.rest_bone_poses), phen)


def to_body_vertices(model, anny_vertices: torch.Tensor, arrays: dict) -> np.ndarray:
    """anny-topology vertices (N, Va, 3) in anny's frame -> the body's vertices (N, V, 3),
    SMPL frame, through the body's stored MakeHuman barycentric correspondence."""
    full = np.zeros((anny_vertices.shape[0], 19158, 3))
    full[:, model.base_mesh_vertex_indices.numpy()] = (anny_vertices @ ANNY_TO_SMPL.T).numpy()
    return np.einsum("vk,nvkc->nvc", arrays["mh_barycentric"], full[:, arrays["mh_corner_ids"]])


def anny_joints(model, bone_poses: torch.Tensor) -> np.ndarray:
    ids = [list(model.bone_labels).index(A.SMPL_FROM_ANNY_BONE[n]) for n in SMPL_JOINT_NAMES]
    return (bone_poses[:, ids, :3, 3] @ ANNY_TO_SMPL.T).numpy()


def smpl_world_rotations(pose: torch.Tensor) -> torch.Tensor:
    """(B, 72) axis-angle -> (B, 24, 3, 3) world rotations of every joint."""
    local = axis_angle_to_matrix(pose.reshape(-1, 24, 3))
    return forward_kinematics(local, local.new_zeros(1, 24, 3), SMPL_PARENTS)[0]


def random_poses(n: int, sigma: float = 0.35, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    pose = torch.randn(n, 72, generator=g, dtype=torch.float64) * sigma
    for name in REST_JOINTS:
        j = SMPL_JOINT_NAMES.index(name)
        pose[:, 3 * j : 3 * j + 3] = 0.0
    return pose


def compare_with_anny(body: str | Path = "open-smpl", n: int = 2, seed: int = 123, model=None) -> dict[str, float]:
    """Joint-regressor error and posed-vertex error (mm) of `body` against anny."""
    model = model or A.load_anny()
    tposed = held_out_bodies(model, n, seed)
    arrays, _ = load_body_arrays(body)
    regressor = torch.as_tensor(arrays["J_regressor"], dtype=torch.float64)
    weights = torch.as_tensor(arrays["weights"], dtype=torch.float64)
    v_rest = torch.as_tensor(to_body_vertices(model, tposed["vertices"], arrays))
    joints_rest = torch.einsum("jv,nvc->njc", regressor, v_rest)
    joint_err = np.linalg.norm(joints_rest.numpy() - anny_joints(model, tposed["bone_poses"]), axis=-1) * 1000

    pose = random_poses(n)
    _, transforms = batch_rigid_transform(axis_angle_to_matrix(pose.reshape(n, 24, 3)), joints_rest, arrays["parents"])
    ours = skin_vertices(v_rest, weights, transforms).numpy()
    # anny: every bone turned by its SMPL joint's world rotation, in anny's frame
    bone_joint = A.bone_to_joint_map(list(model.bone_labels), list(model.bone_parents))
    world = ANNY_TO_SMPL.T @ smpl_world_rotations(pose)[:, bone_joint] @ ANNY_TO_SMPL
    rest_poses = tposed["bone_poses"]
    delta = rest_poses.clone()
    delta[..., :3, :3] = world @ rest_poses[..., :3, :3]
    with torch.no_grad():
        transforms_a, _ = model.get_bone_transforms(delta, rest_poses, pose_parameterization="world-orient")
        theirs = to_body_vertices(model, model.get_skinned_vertices(tposed["vertices"], transforms_a), arrays)
    vertex_err = np.linalg.norm(ours - theirs, axis=-1) * 1000
    return {
        "joint_error_mm_mean": float(joint_err.mean()),
        "joint_error_mm_max": float(joint_err.max()),
        "posed_vertex_error_mm_mean": float(vertex_err.mean()),
        "posed_vertex_error_mm_p99": float(np.percentile(vertex_err, 99)),
        "posed_vertex_error_mm_max": float(vertex_err.max()),
    }
