"""Bone directions of the retargeted SMPL body against the source skeleton's own.

Both sides come from forward kinematics: the SMPL side from the output local rotations
on the target's rest skeleton (what the body model will pose), the source side from the
source's rotations and offsets, in the same world (the retarget keeps its heading). Every SMPL
bone (parent -> child joint) is measured, not only the ones the retarget aims:

- mapped: both ends map to distinct source joints (hips, collars, neck, limbs);
- via: the SMPL bone's source ends coincide (e.g. cgspeed's one chest for SMPL spine2 and
  spine3, ASF's lowerback starting at the root), so the source segment runs to the next
  mapped joint further down the SMPL chain;
- end: SMPL leaves (head, hands, feet) have no child joint; their bone is the source's
  end segment (to its first child or end site), carried on the SMPL side by the leaf
  joint's world rotation from the source's reference pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.motion.fk import forward_kinematics, smpl_forward_kinematics
from h4d.motion.retarget import Retargeted, retarget
from h4d.body.rotations import angle_between
from h4d.motion.skeletons import JointMap
from h4d.motion.source import SourceMotion

MIN_SEGMENT_M = 0.01  # source segments shorter than this (at the reference pose) have no direction


@dataclass(frozen=True)
class BoneSpec:
    label: str
    smpl_from: int
    smpl_to: int | None  # None: an end bone carried by smpl_from's rotation
    source_from: int
    source_to: int
    kind: str  # "mapped", "via", "end"


def bone_specs(motion: SourceMotion, result: Retargeted) -> list[BoneSpec]:
    src = result.source_joints
    _, ref_pos = forward_kinematics(motion.reference[None], motion.offsets, motion.parents)
    ref_pos = ref_pos[0]

    def far_enough(a: int, b: int) -> bool:
        return bool(np.linalg.norm(ref_pos[b] - ref_pos[a]) >= MIN_SEGMENT_M)

    specs = []
    for c, name in enumerate(SMPL_JOINT_NAMES):
        p = SMPL_PARENTS[c]
        if p >= 0 and SMPL_JOINT_NAMES[p] in src and name in src:
            sp = src[SMPL_JOINT_NAMES[p]]
            target, kind, k = src[name], "mapped", c
            # Walk down the SMPL chain (first child) until the source segment has a length.
            while not far_enough(sp, target):
                kids = [j for j, q in enumerate(SMPL_PARENTS) if q == k and SMPL_JOINT_NAMES[j] in src]
                if not kids:
                    break
                k, kind = kids[0], "via"
                target = src[SMPL_JOINT_NAMES[k]]
            if far_enough(sp, target):
                specs.append(BoneSpec(f"{SMPL_JOINT_NAMES[p]}->{name}", p, c, sp, target, kind))
        if name in src and not any(q == c for q in SMPL_PARENTS):
            s = src[name]
            kids = [j for j in range(len(motion.parents)) if motion.parents[j] == s and far_enough(s, j)]
            if kids:
                specs.append(BoneSpec(f"{name} end", c, None, s, kids[0], "end"))
    return specs


def bone_errors(
    motion: SourceMotion,
    result: Retargeted,
    rest_joints: np.ndarray,
    joint_map: JointMap,
    rotations: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per bone label: angle (deg) per source frame between the SMPL bone and the source bone.

    rotations (T, J, 3, 3): the source rotations to compare against (default the motion's
    own; pass `motion.unrepaired` to measure against the file as read)."""
    source_rot = motion.rotations if rotations is None else rotations
    specs = bone_specs(motion, result)
    needed = sorted({s.source_from for s in specs} | {s.source_to for s in specs})
    _, src_pos = forward_kinematics(source_rot, motion.offsets, motion.parents, motion.root_translation, needed=needed)
    smpl_rot, smpl_pos = smpl_forward_kinematics(result.rotations, rest_joints, SMPL_PARENTS, result.trans)
    ends = [s for s in specs if s.kind == "end"]
    ref_rest = {}
    if ends:
        # The leaf's world rotation at the source's reference pose: the end bone's SMPL
        # direction in the leaf's frame is fixed there.
        ref_motion = SourceMotion(
            motion.joint_names,
            motion.parents,
            motion.offsets,
            motion.reference[None],
            np.zeros((1, 3)),
            motion.fps,
            motion.path,
            motion.reference,
            reference_kind=motion.reference_kind,
            kind=motion.kind,
        )
        ref_result = retarget(ref_motion, rest_joints, joint_map, ground=False, reference=result.reference)
        ref_smpl_rot, _ = smpl_forward_kinematics(ref_result.rotations, rest_joints, SMPL_PARENTS, ref_result.trans)
        _, ref_src = forward_kinematics(motion.reference[None], motion.offsets, motion.parents)
        ref_src = ref_src[0]
        for s in ends:
            ref_rest[s.label] = ref_smpl_rot[0, s.smpl_from].T @ (ref_src[s.source_to] - ref_src[s.source_from])
    out = {}
    for s in specs:
        source_dir = src_pos[:, s.source_to] - src_pos[:, s.source_from]
        if s.smpl_to is None:
            smpl_dir = smpl_rot[:, s.smpl_from] @ ref_rest[s.label]
        else:
            smpl_dir = smpl_pos[:, s.smpl_to] - smpl_pos[:, s.smpl_from]
        out[s.label] = angle_between(smpl_dir, source_dir)
    return out
