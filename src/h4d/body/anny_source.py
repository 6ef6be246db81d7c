"""The anny side of the open body build: phenotype sampling, the bone -> SMPL joint map,
and posing anny into SMPL's T-pose. Needs the `anny` package (the `build` extra).

anny is Z up, facing -Y, in an A-pose; SMPL is Y up, facing +Z, in a T-pose. Both are
metres and both put the body's left at +X, so the axis change is (x, y, z) -> (x, z, -y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from h4d.body.joints import SMPL_JOINT_NAMES

# anny's Z-up frame -> SMPL's Y-up frame.
ANNY_TO_SMPL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# The anny bone whose head is each SMPL joint (and whose rotation is that joint's).
SMPL_FROM_ANNY_BONE = {
    "pelvis": "root",
    "left_hip": "upperleg01.L",
    "right_hip": "upperleg01.R",
    "spine1": "spine04",
    "spine2": "spine03",
    "spine3": "spine02",
    "left_knee": "lowerleg01.L",
    "right_knee": "lowerleg01.R",
    "left_ankle": "foot.L",
    "right_ankle": "foot.R",
    "left_foot": "toe3-1.L",
    "right_foot": "toe3-1.R",
    "neck": "neck01",
    "head": "head",
    "left_collar": "clavicle.L",
    "right_collar": "clavicle.R",
    "left_shoulder": "upperarm01.L",
    "right_shoulder": "upperarm01.R",
    "left_elbow": "lowerarm01.L",
    "right_elbow": "lowerarm01.R",
    "left_wrist": "wrist.L",
    "right_wrist": "wrist.R",
    "left_hand": "finger3-1.L",
    "right_hand": "finger3-1.R",
}


def bone_to_joint_map(bone_labels: list[str], bone_parents: list[int]) -> np.ndarray:
    """(num_bones,) SMPL joint index for every anny bone.

    A mapped bone takes its joint; toes go to the foot joint and fingers/metacarpals to
    the hand joint (SMPL has one joint for each); every other bone joins its nearest
    mapped ancestor, which is exact in LBS while that bone stays at rest.
    """
    label_to_joint = {bone: SMPL_JOINT_NAMES.index(j) for j, bone in SMPL_FROM_ANNY_BONE.items()}
    out = np.full(len(bone_labels), -1, dtype=np.int64)
    for b, label in enumerate(bone_labels):
        side = label.rsplit(".", 1)[-1] if "." in label else ""
        if label in label_to_joint:
            out[b] = label_to_joint[label]
        elif label.startswith("toe"):
            out[b] = SMPL_JOINT_NAMES.index("left_foot" if side == "L" else "right_foot")
        elif label.startswith(("finger", "metacarpal")):
            out[b] = SMPL_JOINT_NAMES.index("left_hand" if side == "L" else "right_hand")
    for b in range(len(bone_labels)):  # parents precede children in anny's order
        if out[b] < 0:
            p = bone_parents[b]
            if p < 0:
                raise ValueError(f"anny root bone {bone_labels[b]} has no SMPL joint")
            out[b] = out[p]
    return out


@dataclass
class AnnyBodies:
    """anny bodies for a batch of phenotypes, in anny's own frame and A-pose rest."""

    rest_vertices: torch.Tensor  # (B, V, 3)
    rest_bone_poses: torch.Tensor  # (B, NB, 4, 4)
    faces: np.ndarray  # (F, 3)


def load_anny(topology: str = "anny"):
    import anny

    model = anny.Anny(topology=topology)
    return model.to(torch.float64)


def sample_adult_phenotypes(model, n: int, seed: int) -> dict[str, torch.Tensor]:
    """Adults (morphological age 18–75) of both genders, from anny's calibrated distribution."""
    from anny.shape_distribution import SimpleShapeDistribution

    torch.manual_seed(seed)
    age = torch.distributions.Uniform(torch.tensor(18.0, dtype=torch.float64), torch.tensor(75.0, dtype=torch.float64))
    dist = SimpleShapeDistribution(model, morphological_age_distribution=age)
    _, sample = dist.sample(n)
    return {k: v.to(torch.float64) for k, v in sample.items() if k in model.phenotype_labels}


def rest_bodies(model, phenotypes: dict[str, torch.Tensor]) -> AnnyBodies:
    with torch.no_grad():
        out = model(pose_parameters=None, phenotype_kwargs=phenotypes)
    faces = model.get_triangular_faces().cpu().numpy()
    return AnnyBodies(out["rest_vertices"], out["rest_bone_poses"], faces)


def world_orient_pose(rest_bone_poses: torch.Tensor, world_delta: torch.Tensor) -> torch.Tensor:
    """anny 'world-orient' pose parameters that rotate every bone by `world_delta`
    (B, NB, 3, 3) in world axes (anny frame); heads follow their parents."""
    pose = rest_bone_poses.clone()
    pose[..., :3, :3] = world_delta @ rest_bone_poses[..., :3, :3]
    return pose


def _rotation_between(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(..., 3) unit vectors -> the minimal rotation taking a to b, (..., 3, 3)."""
    a = a / a.norm(dim=-1, keepdim=True)
    b = b / b.norm(dim=-1, keepdim=True)
    v = torch.cross(a, b, dim=-1)
    c = (a * b).sum(-1)
    zero = torch.zeros_like(c)
    vx = torch.stack([zero, -v[..., 2], v[..., 1], v[..., 2], zero, -v[..., 0], -v[..., 1], v[..., 0], zero], -1)
    vx = vx.reshape(*v.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=a.dtype).expand_as(vx)
    return eye + vx + (vx @ vx) / (1.0 + c)[..., None, None]


def tpose_world_deltas(model, rest_bone_poses: torch.Tensor) -> torch.Tensor:
    """Per-bone world rotations (B, NB, 3, 3) taking anny's A-pose to SMPL's T-pose:
    upper arm, forearm and hand each straightened along ±X, each leg turned so the ankle
    is straight below the hip. In 'world-orient' every bone's rotation is absolute, so
    bones we do not set inherit their parent's and stay rigid with it."""
    labels = list(model.bone_labels)
    parents = list(model.bone_parents)
    heads = rest_bone_poses[..., :3, 3]
    batch, num_bones = heads.shape[:2]
    explicit: dict[int, torch.Tensor] = {}
    down = torch.tensor([0.0, 0.0, -1.0], dtype=heads.dtype).expand(batch, 3)
    for side, sign in (("L", 1.0), ("R", -1.0)):
        along = torch.tensor([sign, 0.0, 0.0], dtype=heads.dtype).expand(batch, 3)
        for bone, child in (("upperarm01", "lowerarm01"), ("lowerarm01", "wrist"), ("wrist", "finger3-1")):
            b, c = labels.index(f"{bone}.{side}"), labels.index(f"{child}.{side}")
            explicit[b] = _rotation_between(heads[:, c] - heads[:, b], along)
        hip, ankle = labels.index(f"upperleg01.{side}"), labels.index(f"foot.{side}")
        explicit[hip] = _rotation_between(heads[:, ankle] - heads[:, hip], down)
    world = torch.eye(3, dtype=heads.dtype).repeat(batch, num_bones, 1, 1)
    for b in range(num_bones):  # parents precede children
        if b in explicit:
            world[:, b] = explicit[b]
        elif parents[b] >= 0:
            world[:, b] = world[:, parents[b]]
    return world


def pose_anny(model, rest: AnnyBodies, world_delta: torch.Tensor, phenotypes) -> dict[str, torch.Tensor]:
    """anny's own forward for per-bone world rotations (anny frame, from its A-pose rest)."""
    pose = world_orient_pose(rest.rest_bone_poses, world_delta)
    with torch.no_grad():
        return model(pose_parameters=pose, phenotype_kwargs=phenotypes, pose_parameterization="world-orient")
