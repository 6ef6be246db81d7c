"""Motion quality: twist-safe retargeting, slerp's short arc, glitch repair, foot anchoring,
bone-direction measurement. Synthetic sources with known answers, no data files."""

from __future__ import annotations

import numpy as np
import pytest

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.motion.bones import bone_errors
from h4d.motion.contact import anchor_shift, contact_metrics, horizontal_speed, source_contacts
from h4d.motion.fk import forward_kinematics, smpl_forward_kinematics
from h4d.motion.glitches import find_glitches, repair_glitches
from h4d.motion.resample import resample_rotations
from h4d.motion.retarget import retarget
from h4d.body.rotations import axis_angle_to_matrix, axis_rotation, matrix_to_quaternion, rotation_angle, slerp
from h4d.motion.skeletons import JointMap
from h4d.motion.source import SourceMotion

from test_motion_retarget import REST  # SMPL-topology T-pose (metres, Y up, facing +Z, left at +X)

MAP = JointMap("test", {n: f"src_{n}" for n in SMPL_JOINT_NAMES})
L_SHOULDER = SMPL_JOINT_NAMES.index("left_shoulder")


def smpl_like_source(rotations: np.ndarray, fps: float = 120.0, scale: float = 1.1) -> SourceMotion:
    """A source with SMPL's topology but other proportions (`scale`), standing on y = 0."""
    offsets = REST.copy() * scale
    for j, p in enumerate(SMPL_PARENTS):
        if p >= 0:
            offsets[j] = (REST[j] - REST[p]) * scale
    offsets[0] = 0.0
    t = rotations.shape[0]
    root = np.tile([0.0, 0.9, 0.0], (t, 1))
    return SourceMotion([f"src_{n}" for n in SMPL_JOINT_NAMES], list(SMPL_PARENTS), offsets, rotations, root, fps, None)


def arm_over_the_top(t: int = 240) -> np.ndarray:
    """Left upper arm swung from the T-pose (+X) up and over to -X, through the direction
    opposite its rest bone where a swing-only aim is singular, twisting a full turn."""
    rot = np.broadcast_to(np.eye(3), (t, 24, 3, 3)).copy()
    s = np.linspace(0.0, 1.0, t)
    swing = axis_rotation("z", np.pi * 0.98 * s)  # +X -> nearly -X over the top
    twist = axis_rotation("x", 2 * np.pi * s)  # about the rest bone (X)
    rot[:, L_SHOULDER] = swing @ twist
    return rot


def test_retarget_keeps_twist_and_stays_smooth_through_the_opposite_direction():
    source = smpl_like_source(arm_over_the_top())
    out = retarget(source, REST, MAP, ground=False, anchor_feet=False)
    local = out.rotations[:, L_SHOULDER]
    step = rotation_angle(np.swapaxes(local[:-1], -1, -2) @ local[1:])
    src_step = rotation_angle(np.swapaxes(source.rotations[:-1, L_SHOULDER], -1, -2) @ source.rotations[1:, L_SHOULDER])
    assert step.max() < src_step.max() + 0.1  # no flip anywhere along the path
    # The full rotation (twist included) is transferred: world change equals the source's.
    world, _ = smpl_forward_kinematics(out.rotations, REST, SMPL_PARENTS, out.trans)
    src_world, _ = forward_kinematics(source.rotations, source.offsets, source.parents)
    change_out = world[:, L_SHOULDER] @ world[0, L_SHOULDER].T
    change_src = src_world[:, L_SHOULDER] @ src_world[0, L_SHOULDER].T
    assert rotation_angle(np.swapaxes(change_out, -1, -2) @ change_src).max() < 1e-4
    # And the output's axis-angle poses round-trip to the same rotations.
    back = axis_angle_to_matrix(out.poses.reshape(-1, 24, 3))
    assert rotation_angle(np.swapaxes(back, -1, -2) @ out.rotations).max() < 1e-3


@pytest.mark.parametrize("angles", [(170.0, 190.0), (-175.0, 175.0), (10.0, 350.0)])
def test_slerp_takes_the_short_arc(angles):
    a, b = np.radians(angles)
    rots = axis_rotation("z", np.array([a, b]))
    quats = matrix_to_quaternion(rots)
    quats[1] = -quats[1] if np.dot(quats[0], quats[1]) > 0 else quats[1]  # force the long-way sign
    mid = slerp(quats[0], quats[1], np.array(0.5))
    short = abs((np.degrees(b - a) + 180.0) % 360.0 - 180.0)
    from h4d.body.rotations import quaternion_to_matrix

    m = quaternion_to_matrix(mid)
    assert rotation_angle(rots[0].T @ m) == pytest.approx(short / 2, abs=1e-6)
    assert rotation_angle(rots[1].T @ m) == pytest.approx(short / 2, abs=1e-6)
    # The resampler, fed matrices, gives the same midpoint.
    res = resample_rotations(rots[:, None], np.array([0.5]))[0, 0]
    assert rotation_angle(res.T @ m) < 1e-6


def _joint_track(t: int, fps: float) -> np.ndarray:
    """A smooth 200 deg/s rotation about a tilted axis, (T, 3, 3)."""
    axis = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    return axis_angle_to_matrix(axis * np.radians(200.0) * (np.arange(t) / fps)[:, None])


def test_glitch_spike_is_slerped_across_and_smooth_motion_untouched():
    fps, t = 120.0, 60
    clean = _joint_track(t, fps)
    rot = np.broadcast_to(np.eye(3), (t, 24, 3, 3)).copy()
    rot[:, L_SHOULDER] = clean
    rot[30:32, L_SHOULDER] = clean[30:32] @ axis_rotation("x", np.radians(170.0))  # 2-frame flip
    motion = smpl_like_source(rot, fps)
    fixed, found = repair_glitches(motion)
    assert [(g.joint, g.start, g.stop, g.repaired) for g in found] == [("src_left_shoulder", 30, 32, True)]
    err = rotation_angle(np.swapaxes(fixed.rotations[:, L_SHOULDER], -1, -2) @ clean)
    assert err.max() < 0.05  # slerp between frames 29 and 32 of a constant-rate turn is the turn
    assert np.array_equal(fixed.unrepaired, motion.rotations)
    untouched, none = repair_glitches(smpl_like_source(np.stack([clean] * 24, axis=1), fps))
    assert none == [] and np.array_equal(untouched.rotations[:, 0], clean)


def test_sustained_flip_is_reported_not_guessed():
    fps, t = 120.0, 80
    clean = _joint_track(t, fps)
    flipped = clean.copy()
    flipped[40:] = clean[40:] @ axis_rotation("x", np.radians(160.0))  # stays flipped
    runs = find_glitches(flipped, fps)
    assert len(runs) == 1 and runs[0][0] == 40 and runs[0][3] is False
    assert runs[0][2] == pytest.approx(160.0, abs=3.0)


def test_anchor_shift_removes_target_only_sliding():
    fps, t = 60.0, 120
    time = np.arange(t) / fps
    source = np.zeros((t, 1, 3))
    source[:, 0, 0] = np.where(time < 1.0, 0.0, 0.8 * (time - 1.0))  # planted, then walking away
    source[:, 0, 1] = np.where(time < 1.0, 0.0, 0.2)
    target = source.copy()
    target[:, 0, 0] += 0.15 * time  # proportions make the planted target foot creep
    contacts = source_contacts(source, fps)
    assert contacts[:55, 0].all() and not contacts[65:, 0].any()
    shift = anchor_shift(target, source, contacts)
    fixed = target + shift[:, None]
    both = contacts[1:, 0] & contacts[:-1, 0]
    assert np.abs(np.diff(fixed[:, 0, 0])[both]).max() < 1e-12  # planted foot no longer moves
    assert np.ptp(shift[62:, 0]) < 1e-12  # shift constant while nothing is planted
    before = contact_metrics(target, source, fps, np.zeros(1))
    after = contact_metrics(fixed, source, fps, np.zeros(1))
    assert before["slide_target"] == pytest.approx(0.15, abs=0.01)
    assert after["slide_target"] < 0.01 and after["slide_source"] == pytest.approx(0.0, abs=1e-9)
    assert horizontal_speed(fixed, fps)[80:, 0] == pytest.approx(0.8 + 0.15, abs=1e-9)


def test_bone_errors_measure_every_bone_including_non_aimed_ones():
    rot = arm_over_the_top(60)
    source = smpl_like_source(rot)
    out = retarget(source, REST, MAP, ground=False, anchor_feet=False)
    errors = bone_errors(source, out, REST, MAP)
    assert {"pelvis->left_hip", "spine3->left_collar", "spine3->neck", "left_shoulder->left_elbow"} <= set(errors)
    assert max(e.max() for e in errors.values()) < 1e-3  # same shape up to scale: all bones agree
    # Break a bone the retarget does not aim (the collar offset moves rigidly with spine3).
    bad = out.rotations.copy()
    bad[:, SMPL_JOINT_NAMES.index("spine3")] = axis_rotation("z", np.radians(25.0)) @ bad[:, 9]
    broken = bone_errors(source, type(out)(**{**out.__dict__, "rotations": bad}), REST, MAP)
    assert broken["spine3->left_collar"].mean() > 20.0
    assert broken["left_hip->left_knee"].max() < 1e-3
