"""Retarget a `SourceMotion` onto SMPL's 24-joint skeleton.

Method (NOTES.md, extended): each SMPL joint j takes the world rotation of its source
joint s composed with a constant rest alignment, G_j(t) = W_s(t) C_j
(`h4d.motion.rest_alignment`: from the source's T-pose when it has one, else inferred from
the skeleton and the motion, so the result does not depend on how a rig chooses its local
joint frames), then the SMPL bone is swung onto where the source bone points in this
frame. Bone directions thus follow the source exactly (through chains of several source
joints too), while twist comes from the source joint's rotation. Joints with several
children (pelvis, spine3) are aligned on a left-right and an up direction (Kabsch) and
move rigidly with their source joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.errors import InputError
from h4d.motion import rest_alignment
from h4d.motion.contact import anchor_shift, source_contacts
from h4d.motion.fk import forward_kinematics, smpl_forward_kinematics
from h4d.body.rotations import axis_rotation, matrix_to_axis_angle, rotation_angle, rotation_between
from h4d.motion.skeletons import JointMap, detect_joint_map
from h4d.motion.source import SourceMotion

_SMPL = rest_alignment.SMPL_INDEX
REFERENCE_MODES = ("auto", "pose", "infer")


@dataclass
class BonePair:
    """An SMPL direction (rest_joints[to] - rest_joints[frm]) and the source direction it follows."""

    label: str
    smpl_from: int
    smpl_to: int
    source_dirs: np.ndarray  # (T, 3) world, per source frame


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
    source_joints: dict[str, int] = field(default_factory=dict)  # SMPL joint name -> source joint index
    aim_joints: dict[str, int] = field(default_factory=dict)  # SMPL joint name -> source joint its bone aims at
    root_shift: np.ndarray | None = None  # (T, 3) horizontal root correction added by foot anchoring
    reference: str = "pose"  # how the rest alignment was found: "pose" (the source's T-pose) or "infer"
    notes: list[str] = field(default_factory=list)


def retarget(
    motion: SourceMotion,
    rest_joints: np.ndarray,
    joint_map: JointMap | None = None,
    foot_heights: np.ndarray | None = None,
    ground: bool = True,
    anchor_feet: bool = True,
    reference: str = "auto",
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
    reference: "pose" aligns on the source's reference pose (motion.reference), "infer"
    infers the alignment from the skeleton and the motion (`rest_alignment.inferred`),
    "auto" uses the reference pose when it is an explicit T-pose (motion.reference_kind
    "tpose") or looks like one and its twist agrees with how the knees and elbows bend,
    and infers otherwise (said in `notes`).
    """
    if reference not in REFERENCE_MODES:
        raise InputError(f"reference must be one of {', '.join(REFERENCE_MODES)}, got {reference!r}", motion.path)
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
    mirrored = _sides_swapped(world_pos, src)
    if mirrored:
        src, aim = _swap_sides(src), _swap_sides(aim)
    hinges, hinge_notes = rest_alignment.hinge_axes(world_rot, world_pos, src)
    skeleton = rest_alignment.Skeleton(motion.parents, motion.offsets, motion.joint_names)
    alignment = rest_alignment.inferred(
        world_rot,
        world_pos,
        src,
        aim,
        rest_joints,
        hinges,
        motion.path,
        skeleton,
        rest_alignment.packaged_mean_posture(),
    )
    hinged = rest_alignment.hinged_bones(hinges, src)
    used, notes, posed = _choose_reference(
        reference, motion, ref_rot, ref_pos, src, aim, rest_joints, alignment, hinged
    )
    notes += hinge_notes
    if mirrored:
        notes.insert(
            0,
            "the source's left and right joint names are the other way round (its toes point backwards "
            "from the left-right axis they give): sides swapped",
        )
    if used == "pose":
        # The reference sets every joint but the knees' and elbows' limbs and the ankles, whose
        # twist is their hinge's in both cases (SMPL's knees and elbows bend about fixed rest
        # axes; a rig's T-pose arms are often turned 30 deg or more from that, and an ASF rest's
        # feet 19 deg: docs/motion.md).
        posed = posed if posed is not None else _from_reference(ref_rot, ref_pos, src, aim, rest_joints, motion)
        alignment = rest_alignment.with_hinge_twist(posed, alignment, hinged, ref_rot, src)
    # The alignments are in each joint's own frame, so the output keeps the source world's
    # heading (Y up): the same in both modes and for any rig, and a clip's capture heading is
    # kept (turning every clip to face +Z at its first frame would make headings uniform).

    t = motion.num_frames
    smpl_world = np.zeros((t, 24, 3, 3))
    pairs: list[BonePair] = []
    for j, name in enumerate(SMPL_JOINT_NAMES):
        parent = SMPL_PARENTS[j]
        if name not in src:
            smpl_world[:, j] = np.eye(3) if parent < 0 else smpl_world[:, parent]
            continue
        world = world_rot[:, src[name]] @ alignment[j]
        joint_pairs = rest_alignment.pairs_for(name, src, aim)
        for label, a, b, sa, sb in joint_pairs:
            pairs.append(BonePair(label, a, b, world_pos[:, sb] - world_pos[:, sa]))
        if len(joint_pairs) == 1:
            _, a, b, sa, sb = joint_pairs[0]
            current = world @ (rest_joints[b] - rest_joints[a])
            target = world_pos[:, sb] - world_pos[:, sa]
            world = rotation_between(current, target) @ world
        smpl_world[:, j] = world

    local = smpl_world.copy()
    for j in range(1, 24):
        local[:, j] = np.swapaxes(smpl_world[:, SMPL_PARENTS[j]], -1, -2) @ smpl_world[:, j]

    scale = _leg_scale(world_pos[0], src, rest_joints, motion)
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
        heights = (
            default_foot_heights(rest_joints) if foot_heights is None else np.asarray(foot_heights, dtype=np.float64)
        )
        _, joints = smpl_forward_kinematics(local, rest_joints, SMPL_PARENTS, trans)
        # (A median of the planted landmarks' heights was tried: it sinks dancers who stay
        # on the balls of their feet, 61_11 55 % of frames below -3 cm.)
        shift = float(np.percentile(lowest_sole(joints, heights), GROUND_PERCENTILE))
        trans[:, 1] -= shift
        feet[..., 1] -= shift
    return Retargeted(
        rotations=local,
        poses=matrix_to_axis_angle(local).reshape(t, 72),
        trans=trans,
        fps=motion.fps,
        pairs=pairs,
        source_feet=feet,
        scale=scale,
        joint_map=jm.name,
        ground_shift=shift,
        source_joints=src,
        aim_joints=aim,
        root_shift=root_shift,
        reference=used,
        notes=notes,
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


# "auto" keeps a T-pose-looking rest pose only when its twist agrees with the limbs' hinges
# within this (a rig whose zero pose is a T-pose by position can still be twisted; CMU's
# T-pose arms are 29-37 deg off their elbow hinge, its legs 1-2 deg).
MAX_HINGE_DISAGREEMENT_DEG = 60.0


def _choose_reference(mode, motion, ref_rot, ref_pos, src, aim, rest_joints, inferred, hinged):
    """(the mode used, notes saying why, the reference alignment when it was computed here)."""
    if mode != "auto":
        return mode, [f"rest alignment: {'the reference pose' if mode == 'pose' else 'inferred'} (asked)"], None
    if motion.reference_kind == "tpose":
        return "pose", ["rest alignment: the source's T-pose"], None
    is_tpose, worst = rest_alignment.looks_like_tpose(ref_pos, src)
    if not is_tpose:
        return (
            "infer",
            [
                f"the source's reference pose is not a T-pose ({worst}): rest alignment inferred from the "
                "skeleton and the motion (give a T-pose with --reference-frame or --tpose if it has one)"
            ],
            None,
        )
    posed = _from_reference(ref_rot, ref_pos, src, aim, rest_joints, motion)
    # the knees' and elbows' limbs only: an ASF rest's ankles are 19 deg off their hinge by design
    limbs = [name for name in hinged if name in rest_alignment.HINGED_BONES]
    disagreement = {name: float(rotation_angle(posed[_SMPL[name]].T @ inferred[_SMPL[name]])) for name in limbs}
    worst_limb = max(disagreement, key=disagreement.get, default=None)
    if worst_limb is not None and disagreement[worst_limb] > MAX_HINGE_DISAGREEMENT_DEG:
        return (
            "infer",
            [
                f"the source's rest pose looks like a T-pose but its {worst_limb} is twisted "
                f"{disagreement[worst_limb]:.0f} deg against how the limb bends: rest alignment inferred"
            ],
            None,
        )
    return "pose", ["rest alignment: the source's rest pose (a T-pose)"], posed


def _sides_swapped(pos: np.ndarray, src: dict[str, int]) -> bool:
    """Whether the rig names its left side "right", from world positions (T, J, 3): then the
    body's forward direction from its left-right axis and up (cross(left - right, up)) points
    against where the feet point, in most frames, for both feet."""
    names = ("left_hip", "right_hip", "left_ankle", "right_ankle", "left_foot", "right_foot")
    if not all(n in src for n in names):
        return False
    forward = np.cross(pos[:, src["left_hip"]] - pos[:, src["right_hip"]], [0.0, 1.0, 0.0])
    against = []
    for side in ("left", "right"):
        toes = pos[:, src[f"{side}_foot"]] - pos[:, src[f"{side}_ankle"]]
        against.append(np.mean(np.sum(forward * toes * np.array([1.0, 0.0, 1.0]), axis=-1) < 0) > 0.5)
    return all(against)


def _swap_sides(mapping: dict[str, int]) -> dict[str, int]:
    def other(name: str) -> str:
        for a, b in (("left_", "right_"), ("right_", "left_")):
            if name.startswith(a):
                return b + name[len(a) :]
        return name

    return {other(k): v for k, v in mapping.items()}


def _from_reference(ref_rot, ref_pos, src, aim, rest_joints, motion) -> dict[int, np.ndarray]:
    """rest_alignment.from_reference with the reference turned to face +Z like SMPL's rest:
    the Kabsch alignment of the bones is only twist-neutral between poses that face alike."""
    turn = _facing_correction(ref_pos, src, motion)
    return rest_alignment.from_reference(
        turn @ ref_rot, ref_pos @ turn.T, src, aim, rest_joints, motion.joint_names, motion.path
    )


def _facing_correction(ref_pos: np.ndarray, src: dict[str, int], motion: SourceMotion) -> np.ndarray:
    """Rotation about Y that turns a pose's left-right axis onto +X (SMPL: left side at +X,
    facing +Z)."""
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
        rotations=motion.rotations,
        poses=matrix_to_axis_angle(motion.rotations).reshape(t, 72),
        trans=motion.root_translation,
        fps=motion.fps,
        pairs=[],
        source_feet=np.full((t, 4, 3), np.nan),
        scale=1.0,
        joint_map="smpl",
    )
