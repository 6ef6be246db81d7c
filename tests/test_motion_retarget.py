"""Retargeting on a synthetic BVH whose answer is analytic."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.errors import InputError
from h4d.motion.bvh import read_bvh
from h4d.motion.fk import smpl_forward_kinematics
from h4d.motion.retarget import retarget
from h4d.body.rotations import angle_between, axis_angle_to_matrix, euler_to_matrix
from h4d.motion.skeletons import load_joint_map

# A T-pose skeleton with SMPL's topology (metres, Y up, facing +Z, left at +X).
REST = np.array(
    [
        [0.0, 0.08, 0.015],
        [0.11, 0.06, 0.006],
        [-0.11, 0.06, 0.006],
        [0.0, 0.16, -0.025],
        [0.11, -0.31, 0.037],
        [-0.11, -0.31, 0.037],
        [0.0, 0.23, -0.01],
        [0.11, -0.745, 0.006],
        [-0.11, -0.745, 0.006],
        [0.0, 0.31, -0.012],
        [0.12, -0.8, 0.15],
        [-0.12, -0.8, 0.15],
        [0.0, 0.62, 0.016],
        [0.023, 0.543, 0.03],
        [-0.023, 0.543, 0.03],
        [0.0, 0.716, 0.049],
        [0.175, 0.522, 0.026],
        [-0.175, 0.522, 0.026],
        [0.432, 0.522, 0.026],
        [-0.432, 0.522, 0.026],
        [0.662, 0.522, 0.026],
        [-0.662, 0.522, 0.026],
        [0.768, 0.522, 0.026],
        [-0.767, 0.522, 0.026],
    ]
)
LEAF_TIPS = {
    "head": [0, 0.15, 0],
    "left_foot": [0, 0, 0.06],
    "right_foot": [0, 0, 0.06],
    "left_hand": [0.08, 0, 0],
    "right_hand": [-0.08, 0, 0],
}


def write_bvh(path, rest, frames_deg, root_pos, yaw_deg=0.0, units=100.0):
    """BVH of the SMPL-topology skeleton `rest` (joints named src_<smpl name>), frame 0 an
    all-zero T-pose. frames_deg: {smpl joint: (T, 3) ZXY degrees}; root_pos (T, 3) metres.
    yaw_deg turns the whole file's world (skeleton and motion) about Y."""
    turn = euler_to_matrix(np.array([0.0, yaw_deg, 0.0]), "xyz")
    rest = rest @ turn.T
    t = root_pos.shape[0]
    lines = ["HIERARCHY"]

    def emit(j, depth):
        pad = "  " * depth
        name = "src_" + SMPL_JOINT_NAMES[j]
        off = rest[j] if SMPL_PARENTS[j] < 0 else rest[j] - rest[SMPL_PARENTS[j]]
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v * units:.6f}' for v in off)}")
        chans = (
            "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
            if depth == 0
            else "3 Zrotation Xrotation Yrotation"
        )
        lines.append(f"{pad}  CHANNELS {chans}")
        kids = [c for c, p in enumerate(SMPL_PARENTS) if p == j]
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            tip = np.array(LEAF_TIPS[SMPL_JOINT_NAMES[j]]) @ turn.T
            lines.append(f"{pad}  End Site")
            lines.append(pad + "  {")
            lines.append(f"{pad}    OFFSET {' '.join(f'{v * units:.6f}' for v in tip)}")
            lines.append(pad + "  }")
        lines.append(pad + "}")

    emit(0, 0)
    order = []

    def collect(j):
        order.append(j)
        for c in [c for c, p in enumerate(SMPL_PARENTS) if p == j]:
            collect(c)

    collect(0)
    lines += ["MOTION", f"Frames: {t + 1}", "Frame Time: 0.0083333"]
    zero = [f"{rest[0, 0] * units:.6f}", f"{(rest[0, 1] + 0.9) * units:.6f}", f"{rest[0, 2] * units:.6f}"] + ["0"] * (
        3 * 24
    )
    lines.append(" ".join(zero))
    for f in range(t):
        pos = turn @ root_pos[f]
        vals = [f"{v * units:.6f}" for v in pos]
        for j in order:
            zxy = frames_deg.get(SMPL_JOINT_NAMES[j], np.zeros((t, 3)))[f]
            if yaw_deg:
                # Rotations expressed in the turned world (the whole file turned rigidly).
                r = turn @ euler_to_matrix(zxy, "zxy") @ turn.T
                zxy = _matrix_to_zxy(r)
            vals += [f"{v:.8f}" for v in zxy]
        lines.append(" ".join(vals))
    path.write_text("\n".join(lines) + "\n")
    return path


def _matrix_to_zxy(r):
    # R = Rz(a) Rx(b) Ry(c): r[2,1] = sin(b).
    b = np.arcsin(np.clip(r[2, 1], -1, 1))
    a = np.arctan2(-r[0, 1], r[1, 1])
    c = np.arctan2(-r[2, 0], r[2, 2])
    return np.degrees([a, b, c])


@pytest.fixture
def joint_map(tmp_path):
    path = tmp_path / "map.yaml"
    path.write_text(yaml.safe_dump({n: f"src_{n}" for n in SMPL_JOINT_NAMES}))
    return load_joint_map(path)


def _motion(t=4):
    yaw = np.linspace(0, 90, t)
    frames = {
        "pelvis": np.stack([np.zeros(t), np.zeros(t), yaw], 1),  # Yrotation is the third channel
        "left_knee": np.stack([np.zeros(t), np.linspace(0, 30, t), np.zeros(t)], 1),  # about X
        "left_shoulder": np.stack([np.linspace(0, -45, t), np.zeros(t), np.zeros(t)], 1),  # about Z
    }
    root = np.stack([np.linspace(0, 1, t), np.full(t, 0.95), np.zeros(t)], 1)
    return frames, root


def test_same_skeleton_reproduces_local_rotations(tmp_path, joint_map):
    frames, root = _motion()
    motion = read_bvh(write_bvh(tmp_path / "s.bvh", REST, frames, root))
    assert motion.num_frames == 4  # the T-pose frame is dropped
    assert motion.notes[0].startswith("length scale 0.01")
    out = retarget(motion, REST, joint_map, ground=False)
    aa = out.poses.reshape(-1, 24, 3)
    last = aa[-1]
    np.testing.assert_allclose(last[0], [0, np.pi / 2, 0], atol=1e-6)
    np.testing.assert_allclose(last[4], [np.pi / 6, 0, 0], atol=1e-6)
    np.testing.assert_allclose(last[16], [0, 0, -np.pi / 4], atol=1e-6)
    others = np.delete(last, [0, 4, 16], axis=0)
    np.testing.assert_allclose(others, 0, atol=1e-6)
    # Same leg length, so scale 1: the pelvis moves exactly like the source root (whose
    # BVH position is the root joint's, i.e. REST[0] plus the channel values).
    assert out.scale == pytest.approx(1.0)
    np.testing.assert_allclose(out.trans + REST[0], root + REST[0], atol=1e-5)


def test_bone_directions_follow_source_on_a_different_body(tmp_path, joint_map):
    frames, root = _motion()
    motion = read_bvh(write_bvh(tmp_path / "s.bvh", REST, frames, root))
    # A target with other proportions: longer legs, wider shoulders, shorter spine.
    target = REST.copy()
    target[[4, 5, 7, 8, 10, 11], 1] *= 1.2
    target[[16, 17, 18, 19, 20, 21, 22, 23], 0] *= 1.1
    out = retarget(motion, target, joint_map, ground=False)
    rot = axis_angle_to_matrix(out.poses.reshape(-1, 24, 3))
    _, joints = smpl_forward_kinematics(rot, target, SMPL_PARENTS, out.trans)
    for pair in out.pairs:
        err = angle_between(joints[:, pair.smpl_to] - joints[:, pair.smpl_from], pair.source_dirs)
        if "->" in pair.label:
            assert err.max() < 1e-4, pair.label
    # The source knee bends 30 degrees in the sagittal plane; so does the target's.
    bend = angle_between(joints[:, 7] - joints[:, 4], joints[:, 4] - joints[:, 1])
    assert bend[-1] - bend[0] == pytest.approx(30.0, abs=1e-3)
    # Translation scales with the leg-length ratio.
    legs = lambda r: np.linalg.norm(r[4] - r[1]) + np.linalg.norm(r[7] - r[4])
    assert out.scale == pytest.approx(legs(target) / legs(REST), rel=1e-6)


def test_a_turned_world_gives_the_same_motion_turned(tmp_path, joint_map):
    """The whole file (skeleton and motion) turned 180 deg about Y: the same body poses, and the
    root and its path turned by exactly that (the output keeps the source world's heading)."""
    frames, root = _motion()
    plain = retarget(read_bvh(write_bvh(tmp_path / "a.bvh", REST, frames, root)), REST, joint_map, ground=False)
    turned = retarget(
        read_bvh(write_bvh(tmp_path / "b.bvh", REST, frames, root, yaw_deg=180.0)), REST, joint_map, ground=False
    )
    np.testing.assert_allclose(turned.rotations[:, 1:], plain.rotations[:, 1:], atol=1e-6)
    half_turn = euler_to_matrix(np.array([0.0, 180.0, 0.0]), "xyz")
    np.testing.assert_allclose(turned.rotations[:, 0], half_turn @ plain.rotations[:, 0], atol=1e-6)
    np.testing.assert_allclose(turned.trans + REST[0], (plain.trans + REST[0]) @ half_turn.T, atol=1e-5)


def test_ground_puts_soles_on_the_floor(tmp_path, joint_map):
    frames, root = _motion()
    root[:, 1] += 0.3  # source floor 30 cm lower than ours
    motion = read_bvh(write_bvh(tmp_path / "s.bvh", REST, frames, root))
    heights = np.array([0.08, 0.08, 0.03, 0.03])
    out = retarget(motion, REST, joint_map, foot_heights=heights)
    rot = axis_angle_to_matrix(out.poses.reshape(-1, 24, 3))
    _, joints = smpl_forward_kinematics(rot, REST, SMPL_PARENTS, out.trans)
    sole = np.min(joints[:, [7, 8, 10, 11], 1] - heights, axis=1)
    assert np.percentile(sole, 5) == pytest.approx(0.0, abs=1e-6)


def test_unknown_skeleton_needs_a_map(tmp_path):
    frames, root = _motion()
    motion = read_bvh(write_bvh(tmp_path / "s.bvh", REST, frames, root))
    with pytest.raises(InputError, match="joint-map"):
        retarget(motion, REST)


def test_bad_rest_joints(tmp_path, joint_map):
    frames, root = _motion()
    motion = read_bvh(write_bvh(tmp_path / "s.bvh", REST, frames, root))
    with pytest.raises(InputError, match="rest_joints"):
        retarget(motion, REST[:10], joint_map)
    bad = REST.copy()
    bad[3, 1] = np.nan
    with pytest.raises(InputError):
        retarget(motion, bad, joint_map)


def test_joint_map_file_errors(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("pelvis: hip\nnot_a_joint: x\n")
    with pytest.raises(InputError, match="not_a_joint"):
        load_joint_map(p)
    p.write_text("pelvis: [unclosed\n")
    with pytest.raises(InputError, match="YAML"):
        load_joint_map(p)
    j = tmp_path / "m.json"
    j.write_text('{"left_hip": "a"}')
    with pytest.raises(InputError, match="pelvis"):
        load_joint_map(j)


def test_joint_maps_must_map_the_legs_and_say_what_they_freeze(tmp_path):
    from h4d.motion.skeletons import frozen_joints

    p = tmp_path / "legs.yaml"
    p.write_text(yaml.safe_dump({"pelvis": "hip", "left_hip": "lh", "right_hip": "rh"}))
    with pytest.raises(InputError, match="'left_knee', 'right_knee', 'left_ankle', 'right_ankle'"):
        load_joint_map(p)
    partial = {n: f"src_{n}" for n in SMPL_JOINT_NAMES if n not in ("left_wrist", "left_hand", "head")}
    p.write_text(yaml.safe_dump(partial))
    # the left hand is not "frozen" on its own: its parent (the wrist) is unmapped too
    assert frozen_joints(load_joint_map(p)) == ["head", "left_wrist"]
