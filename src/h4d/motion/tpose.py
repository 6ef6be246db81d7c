"""Which pose of a source is its T-pose: an added first frame, a frame or file the user names.

Retargeting measures motion against the source's T-pose when it knows one
(`h4d.motion.rest_alignment`). cgspeed's BVH conversions add one as frame 0, which the BVH
reader recognises by its exactly zero root rotation; a rig that expresses its joints in
other local frames has the same added frame with other numbers, so it is recognised here by
its geometry instead (frame 0 a T-pose and frame 1 not), once the joint map says which
joints are the limbs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.motion.fk import forward_kinematics
from h4d.motion.rest_alignment import tpose_deviation
from h4d.motion.skeletons import JointMap
from h4d.motion.source import SourceMotion

# An added T-pose frame has every limb within this of the T-pose (cgspeed's: at most 18 deg,
# the forearms; their first motion frames: 27 deg and more).
ADDED_FRAME_LIMIT_DEG = 22.0


def with_reference(
    motion: SourceMotion, joint_map: JointMap, reference_frame: int | None = None, tpose: str | Path | None = None
) -> SourceMotion:
    """The motion with its T-pose reference set: from `tpose` (a file of the same skeleton
    whose first frame is the T-pose), from frame `reference_frame` (kept in the motion), or,
    when neither is given and the reader found none, from an added T-pose frame 0 (dropped)."""
    if motion.smpl_native:
        if reference_frame is not None or tpose is not None:
            raise InputError(
                "SMPL-native motion (AMASS, CAPE) has SMPL's own rest pose: --reference-frame and --tpose do not apply",
                motion.path,
            )
        return motion
    if reference_frame is not None and tpose is not None:
        raise InputError("give --reference-frame or --tpose, not both", motion.path)
    if tpose is not None:
        return _from_file(motion, Path(tpose))
    if reference_frame is not None:
        if not 0 <= reference_frame < motion.num_frames:
            raise InputError(
                f"--reference-frame {reference_frame} is outside the clip's {motion.num_frames} frames", motion.path
            )
        return dataclasses.replace(
            motion,
            reference=motion.rotations[reference_frame].copy(),
            reference_kind="tpose",
            notes=[*motion.notes, f"frame {reference_frame} is the T-pose (asked)"],
        )
    if motion.reference_kind == "tpose" or motion.num_frames < 2:
        return motion
    src = {smpl: motion.index(name) for smpl, name in joint_map.joints.items()}
    _, pos = forward_kinematics(motion.rotations[:2], motion.offsets, motion.parents)
    first, second = (max(tpose_deviation(p, src).values(), default=np.inf) for p in pos)
    if first <= ADDED_FRAME_LIMIT_DEG < second:
        return dataclasses.replace(
            motion,
            reference=motion.rotations[0].copy(),
            reference_kind="tpose",
            rotations=motion.rotations[1:],
            root_translation=motion.root_translation[1:],
            unrepaired=None,
            notes=[
                *motion.notes,
                f"frame 0 is an added T-pose (every limb within {first:.0f} deg): used as reference and dropped",
            ],
        )
    return motion


def _from_file(motion: SourceMotion, path: Path) -> SourceMotion:
    from h4d.motion.bvh import read_bvh
    from h4d.motion.clips import read_motion

    other = read_bvh(path, tpose_frame=False) if path.suffix.lower() == ".bvh" else read_motion(path)
    if [n.lower() for n in other.joint_names] != [n.lower() for n in motion.joint_names]:
        missing = sorted(set(motion.joint_names) - set(other.joint_names))[:4]
        raise InputError(
            f"--tpose file has another skeleton (joints differ{': ' + ', '.join(missing) if missing else ''})", path
        )
    return dataclasses.replace(
        motion,
        reference=other.rotations[0].copy(),
        reference_kind="tpose",
        notes=[*motion.notes, f"T-pose from the first frame of {path.name}"],
    )
