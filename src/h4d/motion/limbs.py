"""Is each limb of an imported clip turned right about its own axis? Measures on SMPL poses.

Bone directions alone cannot see twist: a thigh turned 160 deg about itself points the same
way. These measures can:
- hinge axis: SMPL's knees bend about +X and its elbows about -Y (left) / +Y (right) in the
  rest frame; the median angle between a bent joint's rotation axis and its hinge shows a
  twisted upper limb (the knee or elbow then bends sideways);
- bending backwards: the share of frames a knee or elbow is bent against its hinge;
- foot against knee: the horizontal angle between where the foot points and where the knee
  faces (toe-out is 0-30 deg; a twisted shin or ankle turns the foot sideways or back);
- foot roll: how far a planted foot is turned about its long axis (its left-right axis raised
  outwards: + on the inner edge, - on the outer edge); a standing foot is flat.
"""

from __future__ import annotations

import numpy as np

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.body.rotations import angle_between, matrix_to_axis_angle

J = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
HINGE_AXES = {
    "left_knee": (1.0, 0.0, 0.0),
    "right_knee": (1.0, 0.0, 0.0),
    "left_elbow": (0.0, -1.0, 0.0),
    "right_elbow": (0.0, 1.0, 0.0),
}
BENT_DEG = 30.0  # the hinge axis is measured on frames bent at least this much
BACKWARDS_DEG = 15.0
# Bounds `h4d motion check` and the importer's warnings hold limbs to.
MAX_HINGE_AXIS_DEG = 30.0
MAX_FOOT_KNEE_DEG = 50.0
# CMU's rigs: within 6 in each rig's median trial; the ASF rest aligned alone gave 15-19, subject 135's
# karate clips roll up to 31 in their source (docs/motion.md)
MAX_FOOT_ROLL_DEG = 15.0
PLANTED_SHARE = 0.3  # a foot counts as planted in the frames its ankle is lowest
MAX_BACKWARDS_FRACTION = 0.5  # the importer warns when a joint bends backwards this often


def limb_report(rotations: np.ndarray, joints: np.ndarray | None = None) -> dict[str, dict[str, float]]:
    """SMPL local rotations (T, 24, 3, 3) -> per limb joint: "hinge_axis_deg" (median over
    bent frames, NaN when it never bends), "bent_fraction", "backwards_fraction"; per ankle:
    "foot_knee_deg" (median) and, given the posed joints (T, 24, 3, Y up), "foot_roll_deg"
    (mean over the frames the foot is planted, signed: - on its outer edge)."""
    out: dict[str, dict[str, float]] = {}
    for name, axis in HINGE_AXES.items():
        rotvec = matrix_to_axis_angle(rotations[:, J[name]])  # (T, 3)
        angle = np.linalg.norm(rotvec, axis=-1)
        along = rotvec @ np.asarray(axis)  # signed bend about the hinge (radians)
        bent = angle > np.radians(BENT_DEG)
        deviation = angle_between(rotvec[bent], np.asarray(axis)[None]) if bent.any() else np.array([np.nan])
        out[name] = {
            "hinge_axis_deg": float(np.median(deviation)),
            "bent_fraction": float(bent.mean()),
            "backwards_fraction": float(np.mean(along < -np.radians(BACKWARDS_DEG))),
        }
    world = _world_rotations(rotations)
    for side in ("left", "right"):
        knee_forward = world[:, J[f"{side}_knee"]] @ np.array([0.0, 0.0, 1.0])
        foot_forward = world[:, J[f"{side}_ankle"]] @ np.array([0.0, 0.0, 1.0])
        flat = lambda v: v * np.array([1.0, 0.0, 1.0])  # noqa: E731
        ok = (np.linalg.norm(flat(knee_forward), axis=-1) > 0.3) & (np.linalg.norm(flat(foot_forward), axis=-1) > 0.3)
        angle = angle_between(flat(knee_forward[ok]), flat(foot_forward[ok])) if ok.any() else np.array([np.nan])
        out[f"{side}_ankle"] = {"foot_knee_deg": float(np.median(angle))}
        if joints is not None:
            height = joints[:, J[f"{side}_ankle"], 1]
            planted = height <= np.quantile(height, PLANTED_SHARE)
            outward = world[planted, J[f"{side}_ankle"]] @ np.array([1.0 if side == "left" else -1.0, 0.0, 0.0])
            out[f"{side}_ankle"]["foot_roll_deg"] = float(np.degrees(np.arcsin(np.clip(outward[:, 1], -1, 1))).mean())
    return out


def limb_problems(report: dict[str, dict[str, float]]) -> list[str]:
    """What the report says is wrong, as sentences (empty when every limb is fine)."""
    problems = []
    for name in HINGE_AXES:
        row = report[name]
        if row["hinge_axis_deg"] > MAX_HINGE_AXIS_DEG:
            problems.append(
                f"{name} bends about an axis {row['hinge_axis_deg']:.0f} deg off its hinge "
                "(the limb above it is twisted about its own axis)"
            )
        if row["backwards_fraction"] > MAX_BACKWARDS_FRACTION:
            problems.append(f"{name} bends backwards in {100 * row['backwards_fraction']:.0f}% of frames")
    for side in ("left", "right"):
        angle = report[f"{side}_ankle"]["foot_knee_deg"]
        if angle > MAX_FOOT_KNEE_DEG:
            problems.append(
                f"{side} foot points {angle:.0f} deg away from where its knee faces (twisted shin or ankle)"
            )
        roll = report[f"{side}_ankle"].get("foot_roll_deg", 0.0)
        if abs(roll) > MAX_FOOT_ROLL_DEG:
            problems.append(
                f"{side} foot stands rolled {abs(roll):.0f} deg on its {'outer' if roll < 0 else 'inner'} edge "
                "(an ankle twisted about the foot's long axis)"
            )
    return problems


def _world_rotations(rotations: np.ndarray) -> np.ndarray:
    world = rotations.copy()
    for j in range(1, rotations.shape[1]):
        world[:, j] = world[:, SMPL_PARENTS[j]] @ rotations[:, j]
    return world
