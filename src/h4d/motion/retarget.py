"""Retarget a `SourceMotion` onto SMPL's 24-joint skeleton.

Method (NOTES.md, extended): for each SMPL joint, take the world-rotation change of its
source joint since the source's reference (T-pose-like) pose, apply it on top of a fixed
rest alignment A_j that turns the SMPL T-pose bone onto the source's reference bone,
then swing the SMPL bone onto where the source bone points in this frame. Bone
directions thus follow the source exactly (through chains of several source joints too),
while twist comes from the source joint's rotation. Joints with several children (pelvis,
spine3) are aligned at rest on a left-right and an up direction (Kabsch) and move rigidly
with their source joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.errors import InputError
from h4d.motion.contact import anchor_shift, source_contacts
from h4d.motion.fk import forward_kinematics, smpl_forward_kinematics
from h4d.body.rotations import axis_rotation, kabsch, matrix_to_axis_angle, rotation_between
from h4d.motion.skeletons import JointMap, detect_joint_map
from h4d.motion.source import SourceMotion

_SMPL = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
_CHILDREN = {i: [c for c, p in enumerate(SMPL_PARENTS) if p == i] for i in range(len(SMPL_PARENTS))}
# Multi-child SMPL joints: the left-right pair and the joint their "up" points to.
_MULTI = {"pelvis": (("right_hip", "left_hip"), "neck"), "spine3": (("right_shoulder", "left_shoulder"), "neck")}


@dataclass
class BonePair:
    """An SMPL direction (rest_joints[to] - rest_joints[frm]) and the source direction it follows."""

    label: str
    smpl_from: int
    smpl_to: int
    source_dirs: np.ndarray  # (T, 3) world, facing-corrected, per source frame


@dataclass
class Retargeted:
    rotations: np.ndarray  # (T, 24, 3, 3) SMPL local rotations
    poses: np.ndarray  # (T, 72) axis-angle
    trans: np.ndarray  # (T, 3) metres; pelvis world position = rest_joints[0] + trans
    fps: float
    pairs: list[BonePair]
    source_feet: np.ndarray  # (T, 4, 3) scaled source ankle/foot positions (L ankle, R ankle, L foot, R foot)
    scale: float
    joint_map: str
    ground_shift: float = 0.0  # metres subtracted from trans[:, 1] to put the soles on y = 0
    facing: np.ndarray = field(default_factory=lambda: np.eye(3))  # (3, 3) about Y, source world -> SMPL facing
    source_joints: dict[str, int] = field(default_factory=dict)  # SMPL joint name -> source joint index
    aim_joints: dict[str, int] = field(default_factory=dict)  # SMPL joint name -> source joint its bone aims at
    root_shift: np.ndarray | None = None  # (T, 3) horizontal root correction added by foot anchoring


def retarget(
    motion: SourceMotion, rest_joints: np.ndarray, joint_map: JointMap | None = None,
    foot_heights: np.ndarray | None = None, ground: bool = True, anchor_feet: bool = True,
) -> Retargeted:
    """SourceMotion -> SMPL poses (T, 72) and translation (T, 3) for a target with T-pose
    joints `rest_joints` (24, 3) (Y up, facing +Z).

    foot_heights (4,): height above the sole of the target's left/right ankle and
    left/right foot joints in the T-pose (default: open-smpl's, scaled by leg length).
    ground: shift the clip vertically (one constant) so the soles' 5th-percentile height is
    0; the source floors differ between CMU conversions, and scaling alone leaves feet
    floating or sunk by the difference in ankle heights.
    anchor_feet: shift the root horizontally so the target's ankles/toes stay where the
    scaled source's are while the source foot is planted (`h4d.motion.contact`).
    """
    rest_joints = np.asarray(rest_joints, dtype=np.float64)
    if rest_joints.shape != (24, 3) or not np.all(np.isfinite(rest_joints)):
        raise InputError(f"rest_joints must be finite (24, 3), got {rest_joints.shape}")
    if motion.smpl_native:
        return _passthrough(motion)
    jm = joint_map or detect_joint_map(motion.joint_names, motion.path)
    src = {smpl: motion.index(name) for smpl, name in jm.joints.items()}
    aim = {smpl: motion.index(name) for smpl, name in jm.aim.items()}
    needed = sorted(set(src.values()) | set(aim.values()))

    ref_rot, ref_pos = forward_kinematics(motion.reference[None], motion.offsets, motion.parents, needed=needed)
    world_rot, world_pos = forward_kinematics(
        motion.rotations, motion.offsets, motion.parents, motion.root_translation, needed=needed
    )
    ref_rot, ref_pos = ref_rot[0], ref_pos[0]
    facing = _facing_correction(ref_pos, src, motion)
    ref_rot, ref_pos = facing @ ref_rot, ref_pos @ facing.T
    world_rot, world_pos = facing @ world_rot, world_pos @ facing.T

    t = motion.num_frames
    smpl_world = np.zeros((t, 24, 3, 3))
    pairs: list[BonePair] = []
    for j, name in enumerate(SMPL_JOINT_NAMES):
        parent = SMPL_PARENTS[j]
        if name not in src:
            smpl_world[:, j] = np.eye(3) if parent < 0 else smpl_world[:, parent]
            continue
        s = src[name]
        change = world_rot[:, s] @ ref_rot[s].T  # (T, 3, 3) world rotation since the reference
        joint_pairs = _pairs_for(name, src, aim)
        if not joint_pairs:
            smpl_world[:, j] = change
            continue
        smpl_dirs, ref_dirs = [], []
        for label, a, b, sa, sb in joint_pairs:
            d_ref = ref_pos[sb] - ref_pos[sa]
            if np.linalg.norm(d_ref) < 1e-6:
                raise InputError(f"source joints {motion.joint_names[sa]!r} and {motion.joint_names[sb]!r} coincide; "
                                 f"cannot aim SMPL {label}", motion.path)
            smpl_dirs.append(rest_joints[b] - rest_joints[a])
            ref_dirs.append(d_ref)
            pairs.append(BonePair(label, a, b, world_pos[:, sb] - world_pos[:, sa]))
        align = kabsch(np.array(smpl_dirs), np.array(ref_dirs))
        world = change @ align
        if len(joint_pairs) == 1:
            _, a, b, sa, sb = joint_pairs[0]
            current = (world @ (rest_joints[b] - rest_joints[a]))
            target = world_pos[:, sb] - world_pos[:, sa]
            world = rotation_between(current, target) @ world
        smpl_world[:, j] = world

    local = smpl_world.copy()
    for j in range(1, 24):
        local[:, j] = np.swapaxes(smpl_world[:, SMPL_PARENTS[j]], -1, -2) @ smpl_world[:, j]

    scale = _leg_scale(ref_pos, src, rest_joints, motion)
    pelvis_world = world_pos[:, src["pelvis"]] * scale
    trans = pelvis_world - rest_joints[0]
    feet_names = ("left_ankle", "right_ankle", "left_foot", "right_foot")
    feet = np.stack([world_pos[:, src[n]] if n in src else np.full((t, 3), np.nan) for n in feet_names], axis=1) * scale
    shift = 0.0
    root_shift = np.zeros((t, 3))
    contacts = source_contacts(feet, motion.fps) if np.all(np.isfinite(feet)) else None
    if anchor_feet and contacts is not None:
        _, joints = smpl_forward_kinematics(local, rest_joints, SMPL_PARENTS, trans)
        root_shift = anchor_shift(joints[:, FOOT_JOINTS], feet, contacts)
        trans = trans + root_shift
    if ground:
        heights = default_foot_heights(rest_joints) if foot_heights is None else np.asarray(foot_heights, dtype=np.float64)
        _, joints = smpl_forward_kinematics(local, rest_joints, SMPL_PARENTS, trans)
        # (A median of the planted landmarks' heights was tried: it sinks dancers who stay
        # on the balls of their feet, 61_11 55 % of frames below -3 cm.)
        shift = float(np.percentile(lowest_sole(joints, heights), GROUND_PERCENTILE))
        trans[:, 1] -= shift
        feet[..., 1] -= shift
    return Retargeted(
        rotations=local, poses=matrix_to_axis_angle(local).reshape(t, 72), trans=trans, fps=motion.fps,
        pairs=pairs, source_feet=feet, scale=scale, joint_map=jm.name, ground_shift=shift,
        facing=facing, source_joints=src, aim_joints=aim, root_shift=root_shift,
    )


GROUND_PERCENTILE = 5.0
FOOT_JOINTS = (7, 8, 10, 11)  # left/right ankle, left/right foot (ball)
# open-smpl at mean shape: ankle and ball joints sit 0.0780 m and 0.0265 m above the sole,
# with a hip-knee-ankle leg of 0.866 m; other bodies scale these by their leg length.
_FOOT_HEIGHT_PER_LEG = np.array([0.0780, 0.0780, 0.0265, 0.0265]) / 0.866


def default_foot_heights(rest_joints: np.ndarray) -> np.ndarray:
    return _FOOT_HEIGHT_PER_LEG * _leg_length(rest_joints, _SMPL)


def lowest_sole(joints: np.ndarray, foot_heights: np.ndarray) -> np.ndarray:
    """Estimated height of the lowest sole point per frame from posed joints (T, 24, 3)."""
    return np.min(joints[:, FOOT_JOINTS, 1] - foot_heights, axis=1)


def _pairs_for(name: str, src: dict[str, int], aim: dict[str, int]) -> list[tuple[str, int, int, int, int]]:
    """(label, smpl_from, smpl_to, source_from, source_to) direction pairs for one SMPL joint."""
    j = _SMPL[name]
    if name in _MULTI:
        (right, left), up = _MULTI[name]
        out = []
        if right in src and left in src:
            out.append((f"{name} left-right", _SMPL[right], _SMPL[left], src[right], src[left]))
        far = aim.get(name, src.get(up))
        if far is not None and far != src[name]:
            out.append((f"{name} up", j, _SMPL[up], src[name], far))
        return out
    kids = _CHILDREN[j]
    if len(kids) != 1:
        return []
    child = SMPL_JOINT_NAMES[kids[0]]
    far = aim.get(name, src.get(child))
    if far is None or far == src[name]:
        return []
    return [(f"{name}->{child}", j, kids[0], src[name], far)]


def _facing_correction(ref_pos: np.ndarray, src: dict[str, int], motion: SourceMotion) -> np.ndarray:
    """Rotation about Y that turns the reference pose's left-right axis onto +X (SMPL: left
    side at +X, facing +Z)."""
    for right, left in (("right_hip", "left_hip"), ("right_shoulder", "left_shoulder")):
        if right in src and left in src:
            lateral = ref_pos[src[left]] - ref_pos[src[right]]
            if np.hypot(lateral[0], lateral[2]) > 1e-6:
                # angle that rotates (x, z) onto +X about +Y
                return axis_rotation("y", np.arctan2(lateral[2], lateral[0]))
    raise InputError("joint map needs left/right hips or shoulders to find the facing direction", motion.path)


def _leg_length(pos: np.ndarray, idx: dict[str, int]) -> float | None:
    sides = []
    for side in ("left", "right"):
        names = (f"{side}_hip", f"{side}_knee", f"{side}_ankle")
        if all(n in idx for n in names):
            h, k, a = (pos[idx[n]] for n in names)
            sides.append(np.linalg.norm(k - h) + np.linalg.norm(a - k))
    return float(np.mean(sides)) if sides else None


def _leg_scale(ref_pos: np.ndarray, src: dict[str, int], rest_joints: np.ndarray, motion: SourceMotion) -> float:
    source = _leg_length(ref_pos, src)
    target = _leg_length(rest_joints, _SMPL)
    if source is None or not source > 0:
        raise InputError("joint map needs hips, knees and ankles to scale the root translation", motion.path)
    return target / source


def _passthrough(motion: SourceMotion) -> Retargeted:
    t = motion.num_frames
    return Retargeted(
        rotations=motion.rotations, poses=matrix_to_axis_angle(motion.rotations).reshape(t, 72),
        trans=motion.root_translation, fps=motion.fps, pairs=[], source_feet=np.full((t, 4, 3), np.nan),
        scale=1.0, joint_map="smpl",
    )
