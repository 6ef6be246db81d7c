"""SMPL's 24 joints, their kinematic tree, and the 45 evaluation keypoints."""

from __future__ import annotations

SMPL_JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hand",
    "right_hand",
)

# parent index of each joint (-1 for the root), SMPL's kintree_table[0].
SMPL_PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)

# The 21 vertex keypoints that follow the 24 joints (smplx's SMPL.joints order).
VERTEX_KEYPOINT_NAMES: tuple[str, ...] = (
    "nose",
    "right_eye",
    "left_eye",
    "right_ear",
    "left_ear",
    "left_big_toe",
    "left_small_toe",
    "left_heel",
    "right_big_toe",
    "right_small_toe",
    "right_heel",
    "left_thumb",
    "left_index",
    "left_middle",
    "left_ring",
    "left_pinky",
    "right_thumb",
    "right_index",
    "right_middle",
    "right_ring",
    "right_pinky",
)

KEYPOINT_NAMES: tuple[str, ...] = SMPL_JOINT_NAMES + VERTEX_KEYPOINT_NAMES

# Joints whose rotations condition the clothing (hips, knees, spine, neck, collars,
# shoulders, elbows): REFERENCE.md, Shape-Comp.
CLOTHING_JOINTS: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 9, 12, 13, 14, 16, 17, 18, 19)

NUM_JOINTS = 24
NUM_BETAS = 10
POSE_DIM = 72
