import re

import numpy as np
import pytest

from h4d.body.rotations import axis_rotation
from h4d.motion.limbs import limb_problems, limb_report

J = {
    "left_hip": 1,
    "right_hip": 2,
    "left_knee": 4,
    "right_knee": 5,
    "left_ankle": 7,
    "right_ankle": 8,
    "left_shoulder": 16,
    "left_elbow": 18,
    "right_elbow": 19,
}


def walking_like(frames: int = 120) -> np.ndarray:
    """SMPL local rotations (T, 24, 3, 3): knees bending about +X up to 70 deg, elbows about
    -Y / +Y (left / right) up to 90 deg, hips swinging: every limb right."""
    t = np.linspace(0, 4 * np.pi, frames)
    rot = np.broadcast_to(np.eye(3), (frames, 24, 3, 3)).copy()
    for side, phase in (("left", 0.0), ("right", np.pi)):
        rot[:, J[f"{side}_hip"]] = axis_rotation("x", -0.5 * np.sin(t + phase))
        rot[:, J[f"{side}_knee"]] = axis_rotation("x", np.radians(35) * (1 + np.sin(t + phase)))
    rot[:, J["left_elbow"]] = axis_rotation("y", -np.radians(45) * (1 + np.sin(t)))
    rot[:, J["right_elbow"]] = axis_rotation("y", np.radians(45) * (1 + np.sin(t)))
    return rot


def test_a_right_clip_has_no_limb_problems():
    report = limb_report(walking_like())
    assert report["left_knee"]["hinge_axis_deg"] < 1 and report["right_elbow"]["hinge_axis_deg"] < 1
    assert report["left_knee"]["backwards_fraction"] == 0
    assert report["left_ankle"]["foot_knee_deg"] < 1
    assert limb_problems(report) == []


def test_a_thigh_twisted_about_itself_is_caught():
    """The failure of issue 9: the thigh turned 160 deg about its own axis (the bone still
    points the same way) while the shin keeps its world rotation: the knee then bends about
    an axis far from its hinge."""
    rot = walking_like()
    twist = axis_rotation("y", np.radians(160.0))  # about the thigh's rest direction (-Y)
    rot[:, J["left_hip"]] = rot[:, J["left_hip"]] @ twist
    rot[:, J["left_knee"]] = twist.T @ rot[:, J["left_knee"]]
    report = limb_report(rot)
    assert report["left_knee"]["hinge_axis_deg"] > 60
    problems = " | ".join(limb_problems(report))
    assert "left_knee bends about an axis" in problems
    assert "right_knee" not in problems


@pytest.mark.parametrize("joint,axis,sign", [("left_knee", "x", -1), ("right_elbow", "y", -1)])
def test_bending_backwards_is_caught(joint, axis, sign):
    rot = walking_like()
    rot[:, J[joint]] = axis_rotation(axis, sign * np.radians(40) * np.ones(rot.shape[0]))
    report = limb_report(rot)
    assert report[joint]["backwards_fraction"] == 1.0
    assert any(f"{joint} bends backwards" in p for p in limb_problems(report))


def test_a_foot_standing_on_its_edge_is_caught():
    """Planted frames are those whose ankle is lowest; a foot rolled 25 deg about its long axis
    there is reported, with its edge (the ASF rest's feet, aligned on that rest alone: 15-19)."""
    from h4d.body.joints import SMPL_PARENTS
    from h4d.motion.clips import default_rest_joints
    from h4d.motion.fk import smpl_forward_kinematics

    rest = default_rest_joints()
    rot = walking_like()
    _, joints = smpl_forward_kinematics(rot, rest, SMPL_PARENTS, np.zeros((len(rot), 3)))
    report = limb_report(rot, joints)
    assert abs(report["left_ankle"]["foot_roll_deg"]) < 1 and abs(report["right_ankle"]["foot_roll_deg"]) < 1
    assert limb_problems(report) == []
    # roll both feet onto their outer edges: the left about +Z (its +X outward side down), the right the other way
    rot[:, J["left_ankle"]] = rot[:, J["left_ankle"]] @ axis_rotation("z", -np.radians(25.0))
    rot[:, J["right_ankle"]] = rot[:, J["right_ankle"]] @ axis_rotation("z", np.radians(25.0))
    _, joints = smpl_forward_kinematics(rot, rest, SMPL_PARENTS, np.zeros((len(rot), 3)))
    report = limb_report(rot, joints)
    for side in ("left", "right"):  # less than 19: the planted legs are pitched, which tilts the roll axis
        assert -25.5 < report[f"{side}_ankle"]["foot_roll_deg"] < -19.0
    problems = " | ".join(limb_problems(report))
    assert re.search(r"left foot stands rolled 2\d deg on its outer edge", problems)
    assert re.search(r"right foot stands rolled 2\d deg on its outer edge", problems)
