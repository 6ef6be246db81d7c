"""The body model: SMPL-format files (open-smpl built from anny, or a user's SMPL) and a
batched, differentiable linear-blend-skinning layer."""

from h4d.body.joints import CLOTHING_JOINTS, KEYPOINT_NAMES, SMPL_JOINT_NAMES, SMPL_PARENTS

__all__ = ["SMPL_JOINT_NAMES", "SMPL_PARENTS", "KEYPOINT_NAMES", "CLOTHING_JOINTS"]
