"""Retargeting does not depend on how a rig chooses its local joint frames (issue 9).

Real CMU clips are re-expressed with random local joint frames (h4d.motion.reframe: the same
world motion, a contorted zero-rotation pose) and imported again; the SMPL poses must not
change, with the T-pose frame kept (exactly) and without any T-pose (inferred from the
skeleton and the motion, within the bounds measured in docs/motion.md).
"""

import dataclasses

import numpy as np
import pytest

from h4d.body.joints import SMPL_JOINT_NAMES
from h4d.body.rotations import axis_rotation, rotation_angle
from h4d.errors import InputError
from h4d.motion.bvh import read_bvh, write_bvh
from h4d.motion.clips import default_rest_joints, import_motion, read_motion
from h4d.motion.reframe import random_frames, reframe
from h4d.motion.retarget import retarget

pytestmark = pytest.mark.shared_data

BVH_TRIALS = ("60/60_01.bvh", "05/05_01.bvh")
# Joints whose alignment the skeleton, the knee / elbow hinges or the training motions' mean
# posture (spine, neck, collars) determine; the others (wrists, hands, head) have a cue only on
# some rigs (eyes, knuckles) and are otherwise carried over from their parent by the clip's mean
# posture alone (docs/motion.md has the measured differences).
DETERMINED = (
    "pelvis",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "spine1",
    "spine2",
    "spine3",
    "neck",
    "left_collar",
    "right_collar",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
)


def pose_differences(a, b) -> np.ndarray:
    """Per-frame, per-joint angle (deg) between two imports' SMPL local rotations (T, 24)."""
    assert a.rotations.shape == b.rotations.shape
    return rotation_angle(np.swapaxes(a.rotations, -1, -2) @ b.rotations)


def assert_same_poses(a, b, median_deg, p95_deg, joints=SMPL_JOINT_NAMES):
    diff = pose_differences(a, b)
    for name in joints:
        j = SMPL_JOINT_NAMES.index(name)
        med, p95 = np.median(diff[:, j]), np.percentile(diff[:, j], 95)
        assert med <= median_deg and p95 <= p95_deg, f"{name}: median {med:.2f} p95 {p95:.2f} deg"


@pytest.fixture(scope="module")
def rest():
    return default_rest_joints()


def test_bvh_writes_and_reads_back_the_same_motion(shared_data_root, tmp_path):
    motion = read_bvh(shared_data_root / "cmu/bvh" / BVH_TRIALS[0])
    assert motion.reference_kind == "tpose"
    back = read_bvh(write_bvh(motion, tmp_path / "copy.bvh", reference_frame=True))
    assert back.joint_names == motion.joint_names and back.reference_kind == "tpose"
    np.testing.assert_allclose(back.offsets, motion.offsets, atol=1e-6)
    np.testing.assert_allclose(back.rotations, motion.rotations, atol=1e-5)
    np.testing.assert_allclose(back.reference, motion.reference, atol=1e-5)
    np.testing.assert_allclose(back.root_translation, motion.root_translation, atol=1e-6)


@pytest.mark.parametrize("trial", BVH_TRIALS)
def test_a_reframed_bvh_with_its_tpose_frame_imports_the_same_poses(shared_data_root, tmp_path, trial, rest):
    original = shared_data_root / "cmu/bvh" / trial
    motion = read_bvh(original)
    frames = random_frames(len(motion.joint_names), seed=3)
    moved = write_bvh(reframe(motion, frames, keep_reference=True), tmp_path / "reframed.bvh", reference_frame=True)
    # the added frame no longer has a zero root rotation: found by its geometry
    assert read_bvh(moved).reference_kind == "rest"
    source, base, _, _ = import_motion(original, rest_joints=rest, repair=False)
    reframed_source, other, _, _ = import_motion(moved, rest_joints=rest, repair=False)
    assert reframed_source.reference_kind == "tpose" and other.reference == "pose"
    assert reframed_source.num_frames == source.num_frames
    assert_same_poses(base, other, median_deg=1.0, p95_deg=2.0)
    np.testing.assert_allclose(other.trans, base.trans, atol=2e-3)


def test_a_reframed_asf_rig_imports_the_same_poses(shared_data_root, rest):
    motion = read_motion(shared_data_root / "cmu/asfamc/01/01_01.amc")
    reframed = reframe(motion, random_frames(len(motion.joint_names), seed=4), keep_reference=True)
    assert_same_poses(retarget(motion, rest), retarget(reframed, rest), median_deg=1.0, p95_deg=2.0)


@pytest.mark.parametrize("trial", BVH_TRIALS)
def test_a_rig_without_any_tpose_gets_its_alignment_inferred(shared_data_root, tmp_path, trial, rest):
    original = shared_data_root / "cmu/bvh" / trial
    motion = read_bvh(original)
    contorted = reframe(motion, random_frames(len(motion.joint_names), seed=5), keep_reference=False)
    path = write_bvh(contorted, tmp_path / "no_tpose.bvh", reference_frame=False)
    source, inferred, _, _ = import_motion(path, rest_joints=rest, repair=False)
    assert inferred.reference == "infer"
    assert any("not a T-pose" in note for note in source.notes)
    # exactly the alignment the original rig gets when it is inferred too: nothing depends on the frames
    assert_same_poses(retarget(motion, rest, reference="infer"), inferred, median_deg=0.05, p95_deg=0.05)
    # and against the T-pose import: the determined joints agree closely, the rest within the mean posture
    _, base, _, _ = import_motion(original, rest_joints=rest, repair=False)
    assert_same_poses(base, inferred, median_deg=8.0, p95_deg=10.0, joints=DETERMINED)
    assert_same_poses(base, inferred, median_deg=45.0, p95_deg=50.0)
    # the pelvis's "up" from the first spine segment (a straight T-pose chain), not the clip's
    # mean trunk flexion (5 deg before)
    assert_same_poses(base, inferred, median_deg=2.5, p95_deg=3.0, joints=("pelvis", "left_hip", "right_hip"))
    # the collars' twist from the training motions' mean posture (10.5 deg from the rest pose's)
    assert_same_poses(
        base,
        inferred,
        median_deg=3.0,
        p95_deg=3.0,
        joints=("left_collar", "right_collar", "left_shoulder", "right_shoulder"),
    )
    if "leftEye" in motion.joint_names:  # Daz rigs: the eyes give the head's left-right axis, the
        # world's up its pitch (the clip's mean head is upright to within a few degrees)
        assert_same_poses(base, inferred, median_deg=6.0, p95_deg=6.0, joints=("head",))
    if "lPinky1" in motion.joint_names:  # and the knuckles the wrists' twist (17-24 deg before; the
        # rig's T-pose hand is rolled ~9 deg from palms-down, docs/motion.md)
        assert_same_poses(base, inferred, median_deg=12.0, p95_deg=14.0, joints=("left_wrist", "right_wrist"))


def test_skeleton_cues_see_through_any_local_frames():
    from h4d.motion.rest_alignment import Skeleton

    # root -> a (zero length) -> b -> c -> c_end; b also has two eyes
    parents = [-1, 0, 1, 2, 3, 2, 2]
    offsets = np.array(
        [[0, 0, 0], [0, 0, 0], [0, 0.3, 0], [0, 0.2, 0.05], [0.1, 0, 0], [0.03, 0.05, 0.08], [-0.03, 0.05, 0.08]], float
    )
    skeleton = Skeleton(parents, offsets, ["root", "a", "b", "c", "c_end", "rightEye", "leftEye"])
    assert skeleton.eyes(2) == (5, 6) and skeleton.eyes(3) is None
    assert Skeleton(parents, offsets).eyes(2) is None  # no names, no eyes
    assert skeleton.first_segment(0, 3) is None  # its first segment (root -> a) has no length
    np.testing.assert_allclose(skeleton.first_segment(1, 3), [0, 0.3, 0])
    assert skeleton.first_segment(2, 3) is None  # a direct child: the bone itself, not a chain
    np.testing.assert_allclose(skeleton.only_child(3), [0.1, 0, 0])
    assert skeleton.only_child(2) is None  # three children: no single direction
    assert skeleton.only_child(0) is None  # its one child has no length: no direction
    np.testing.assert_allclose(skeleton.only_child(1), [0, 0.3, 0])
    # a hand with index and little finger children: the line across its knuckles
    hand = Skeleton(
        [-1, 0, 0, 0, 0],
        np.array([[0, 0, 0], [0.08, 0, 0.03], [0.08, 0, -0.03], [0.03, 0, 0.04], [0.09, 0, 0]], float),
        ["lHand", "lIndex1", "lPinky1", "lThumb1", "lMid1"],
    )
    np.testing.assert_allclose(hand.knuckles(0), [0, 0, 0.06], atol=1e-12)
    assert (
        Skeleton(
            [-1, 0, 0],
            np.array([[0, 0, 0], [0.08, 0, 0.03], [0.09, 0, 0]], float),
            ["lhand", "lefthandindex1", "lfingers"],
        ).knuckles(0)
        is None
    )  # no little finger: no line
    assert skeleton.knuckles(2) is None


def test_a_carried_joint_takes_the_mean_posture_it_is_given():
    """C_j = mean(W_s^T W_p) C_p M_j: the clip's mean SMPL local rotation of j is then M_j
    (the identity without a mean posture), whatever the source's frames."""
    from h4d.body.joints import SMPL_PARENTS
    from h4d.body.rotations import axis_angle_to_matrix
    from h4d.motion.rest_alignment import _carried_from_parent, mean_rotation

    rng = np.random.default_rng(0)

    def random_rotation(scale=np.pi):
        axis = rng.normal(size=3)
        return axis_angle_to_matrix(axis / np.linalg.norm(axis) * rng.uniform(0, scale))

    j = SMPL_JOINT_NAMES.index("left_collar")
    p = SMPL_PARENTS[j]
    frames = 200
    world_p = np.stack([random_rotation() for _ in range(frames)])
    offset = random_rotation()  # how the rig's collar frame sits on its spine's
    wobble = np.stack([random_rotation(np.radians(10)) for _ in range(frames)])
    world_s = world_p @ offset @ wobble
    world = np.zeros((frames, 30, 3, 3))
    world[:, 3], world[:, 7] = world_p, world_s
    src = {SMPL_JOINT_NAMES[p]: 3, "left_collar": 7}
    done = {p: random_rotation()}
    posture = np.tile(np.eye(3), (24, 1, 1))
    posture[j] = random_rotation(np.radians(30))
    for given, expected in ((None, np.eye(3)), (posture, posture[j])):
        c_j = _carried_from_parent(j, 7, world, src, done, given)
        local = np.swapaxes(world_p @ done[p], -1, -2) @ world_s @ c_j  # SMPL local rotations (T, 3, 3)
        assert rotation_angle(mean_rotation(local).T @ expected) < 1.0
    # a joint outside MEAN_POSTURE_JOINTS keeps the rest pose as its mean
    wrist = SMPL_JOINT_NAMES.index("left_wrist")
    src = {SMPL_JOINT_NAMES[SMPL_PARENTS[wrist]]: 3, "left_wrist": 7}
    posture[wrist] = posture[j]
    done = {SMPL_PARENTS[wrist]: done[p]}
    c_w = _carried_from_parent(wrist, 7, world, src, done, posture)
    local = np.swapaxes(world_p @ done[SMPL_PARENTS[wrist]], -1, -2) @ world_s @ c_w
    assert rotation_angle(mean_rotation(local)) < 1.0


def test_a_chain_posed_in_the_mean_posture_bends_at_the_mean_posture_joints_only():
    """mean_posture_position: the rest chain from an ancestor's frame, posed by the
    MEAN_POSTURE_JOINTS between (SMPL's side of a direction the clip's mean gives)."""
    from h4d.motion.rest_alignment import mean_posture_position

    rest = default_rest_joints()
    idx = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
    identity = np.tile(np.eye(3), (24, 1, 1))
    np.testing.assert_allclose(
        mean_posture_position(idx["neck"], idx["pelvis"], rest, identity),
        rest[idx["neck"]] - rest[idx["pelvis"]],
        atol=1e-12,
    )
    posture = identity.copy()
    posture[idx["spine1"]] = axis_rotation("x", np.radians(90.0))
    posture[idx["pelvis"]] = axis_rotation("y", np.radians(50.0))  # the frame's own: ignored
    posture[idx["left_hip"]] = posture[idx["spine1"]]  # not a mean-posture joint: ignored
    up = rest[idx["spine1"]] - rest[idx["pelvis"]]
    bent = posture[idx["spine1"]] @ (rest[idx["neck"]] - rest[idx["spine1"]])
    np.testing.assert_allclose(mean_posture_position(idx["neck"], idx["pelvis"], rest, posture), up + bent, atol=1e-12)
    np.testing.assert_allclose(
        mean_posture_position(idx["left_knee"], idx["pelvis"], rest, posture),
        rest[idx["left_knee"]] - rest[idx["pelvis"]],
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="ancestor"):
        mean_posture_position(idx["left_knee"], idx["spine1"], rest, posture)


def test_the_packaged_mean_posture_is_a_set_of_rotations():
    from h4d.motion.rest_alignment import MEAN_POSTURE_JOINTS, packaged_mean_posture

    posture = packaged_mean_posture()
    assert posture.shape == (24, 3, 3)
    np.testing.assert_allclose(
        posture @ np.swapaxes(posture, -1, -2), np.broadcast_to(np.eye(3), posture.shape), atol=1e-9
    )
    angles = dict(zip(SMPL_JOINT_NAMES, rotation_angle(posture)))
    # CMU's mean posture: knees bent ~40 deg, arms down ~90 deg from the T-pose; the prior's
    # joints are within 20 deg of the rest pose
    assert 30 < angles["left_knee"] < 50 and 70 < angles["left_shoulder"] < 110
    assert all(angles[name] < 20 for name in MEAN_POSTURE_JOINTS)


def insert_twist_bone(motion, joint: str, turns_deg: np.ndarray):
    """The same world motion with a twist bone halfway along the bone into `joint` that
    turns by `turns_deg` (T,) about the bone; `joint` then rotates against the twist bone."""
    j = motion.joint_names.index(joint)
    p = int(motion.parents[j])
    axis = motion.offsets[j] / np.linalg.norm(motion.offsets[j])
    # rotation about `axis` by the given angles (Rodrigues)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    ang = np.radians(turns_deg)[:, None, None]
    twist = np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * (k @ k)  # (T, 3, 3)
    names = motion.joint_names[:j] + [f"{joint}_twist"] + motion.joint_names[j:]
    parents = (
        [q if q < j else q + 1 for q in motion.parents[:j]]
        + [p]
        + [(q if q < j else q + 1) if i != j else j for i, q in enumerate(motion.parents[j:], start=j)]
    )
    offsets = np.concatenate([motion.offsets[:j], motion.offsets[j : j + 1] / 2, motion.offsets[j:]])
    offsets[j + 1] = motion.offsets[j] / 2  # along the twist axis: the same in the twist bone's frame
    rotations = np.concatenate([motion.rotations[:, :j], twist[:, None], motion.rotations[:, j:]], axis=1)
    rotations[:, j + 1] = np.swapaxes(twist, -1, -2) @ motion.rotations[:, j]
    reference = np.concatenate([motion.reference[:j], np.eye(3)[None], motion.reference[j:]])
    return dataclasses.replace(
        motion,
        joint_names=names,
        parents=np.array(parents),
        offsets=offsets,
        rotations=rotations,
        reference=reference,
        unrepaired=None,
        glitches=[],
    )


def test_extra_twist_bones_between_the_mapped_joints_change_nothing(shared_data_root, rest):
    motion = read_bvh(shared_data_root / "cmu/bvh" / BVH_TRIALS[0])
    turns = 40 * np.sin(np.linspace(0, 6, motion.num_frames))
    twisted = insert_twist_bone(insert_twist_bone(motion, "lForeArm", turns), "rShin", -turns)
    assert_same_poses(retarget(motion, rest), retarget(twisted, rest), median_deg=0.5, p95_deg=1.0)
    contorted = reframe(twisted, random_frames(len(twisted.joint_names), seed=6), keep_reference=False)
    assert_same_poses(retarget(motion, rest, reference="infer"), retarget(contorted, rest), median_deg=0.5, p95_deg=1.0)


def test_a_rest_pose_twisted_about_the_bones_is_not_trusted(shared_data_root, rest):
    """Frames that only turn bones about themselves keep the rest pose's geometry (it still
    looks like a T-pose) but not its twist: the hinges catch it."""
    motion = read_bvh(shared_data_root / "cmu/bvh" / BVH_TRIALS[0])
    base = retarget(motion, rest)
    frames = np.broadcast_to(np.eye(3), (len(motion.joint_names), 3, 3)).copy()
    for name in ("lShldr", "rShldr", "lThigh"):
        j = motion.joint_names.index(name)
        child = int(np.nonzero(motion.parents == j)[0][0])
        axis = motion.offsets[child] / np.linalg.norm(motion.offsets[child])
        # a half turn about the bone (a rotation that maps the child's offset onto itself)
        frames[j] = 2 * np.outer(axis, axis) - np.eye(3)
    twisted = retarget(reframe(motion, frames, keep_reference=False), rest)
    assert twisted.reference == "infer"
    assert_same_poses(base, twisted, median_deg=8.0, p95_deg=10.0, joints=DETERMINED)


def test_reference_frame_and_tpose_options(shared_data_root, tmp_path, rest):
    original = shared_data_root / "cmu/bvh" / BVH_TRIALS[0]
    motion = read_bvh(original)
    # the T-pose as a separate one-frame file, and the motion without it
    tpose = write_bvh(
        dataclasses.replace(motion, rotations=motion.reference[None], root_translation=motion.root_translation[:1]),
        tmp_path / "tpose.bvh",
    )
    bare = write_bvh(motion, tmp_path / "bare.bvh")
    _, base, _, _ = import_motion(original, rest_joints=rest, repair=False)
    source, with_file, _, _ = import_motion(bare, rest_joints=rest, repair=False, tpose=tpose)
    assert source.reference_kind == "tpose"
    assert_same_poses(base, with_file, median_deg=0.01, p95_deg=0.01)
    framed = write_bvh(motion, tmp_path / "framed.bvh", reference_frame=True)
    source, chosen, _, _ = import_motion(framed, rest_joints=rest, repair=False, reference_frame=0)
    assert chosen.rotations.shape[0] == base.rotations.shape[0] + 1  # a named frame stays in the clip
    with pytest.raises(InputError, match="outside the clip"):
        import_motion(framed, rest_joints=rest, reference_frame=10**6)
    with pytest.raises(InputError, match="not both"):
        import_motion(framed, rest_joints=rest, reference_frame=0, tpose=tpose)
    with pytest.raises(InputError, match="another skeleton"):
        import_motion(bare, rest_joints=rest, tpose=shared_data_root / "cmu/bvh/131/131_01.bvh")
    with pytest.raises(InputError, match="reference must be one of"):
        retarget(motion, rest, reference="guess")


def test_a_rig_that_names_its_sides_the_other_way_round_imports_the_same(shared_data_root, rest):
    """Joint names mirrored (every 'l' joint called 'r' and back): the feet show which side is
    which, so the import is the same body, not a mirrored or backwards one."""
    motion = read_bvh(shared_data_root / "cmu/bvh" / BVH_TRIALS[0])
    swap = {}
    for name in motion.joint_names:
        if name[:1] in "lr" and name[1:2].isupper():
            swap[name] = ("r" if name[0] == "l" else "l") + name[1:]
    renamed = [swap.get(n, n) for n in motion.joint_names]
    assert len(swap) > 20 and len(set(renamed)) == len(renamed)
    mirrored = dataclasses.replace(motion, joint_names=renamed, unrepaired=None, glitches=[])
    base, other = retarget(motion, rest), retarget(mirrored, rest)
    assert any("other way round" in n for n in other.notes) and not any("other way round" in n for n in base.notes)
    assert_same_poses(base, other, median_deg=0.01, p95_deg=0.01)


def test_an_asf_motion_written_as_bvh_imports_the_same(shared_data_root, rest):
    from h4d.motion.check import asf_against_bvh

    motion = read_motion(shared_data_root / "cmu/asfamc/02/02_01.amc")
    table = asf_against_bvh(motion, retarget(motion, rest), rest)
    assert table.shape == (24, 2) and table.max() < 0.01


def _planted_foot_roll(result, rest) -> np.ndarray:
    """Each foot's planted-foot roll (deg, `h4d.motion.limbs`), left and right."""
    from h4d.body.joints import SMPL_PARENTS
    from h4d.motion.fk import smpl_forward_kinematics
    from h4d.motion.limbs import limb_report

    _, joints = smpl_forward_kinematics(result.rotations, rest, SMPL_PARENTS, result.trans)
    report = limb_report(result.rotations, joints)
    return np.array([report[f"{side}_ankle"]["foot_roll_deg"] for side in ("left", "right")])


def test_an_asf_rig_stands_on_flat_feet(shared_data_root, rest, monkeypatch):
    """CMU's ASF rest stands with each leg 20 deg out from the vertical; aligned on that rest,
    the feet lay rolled 15-19 deg on their outer edges whenever the actor stood. The ankle's twist comes from
    the knee's hinge, as without a T-pose, and the toes turn with the foot."""
    from h4d.motion import rest_alignment

    motion = read_motion(shared_data_root / "cmu/asfamc/01/01_01.amc")
    result = retarget(motion, rest)
    assert result.reference == "pose"
    np.testing.assert_array_less(np.abs(_planted_foot_roll(result, rest)), 5.0)
    # aligned on the rest pose alone (the former import), the same feet roll on their edges
    monkeypatch.setattr(rest_alignment, "HINGE_CARRIED", {})
    np.testing.assert_array_less(10.0, np.abs(_planted_foot_roll(retarget(motion, rest), rest)))


def test_the_toes_turn_with_a_re_aligned_foot():
    from h4d.motion.rest_alignment import SMPL_INDEX, with_hinge_twist

    rng = np.random.default_rng(0)

    def rot():
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        return q * np.sign(np.linalg.det(q))

    ankle, foot = SMPL_INDEX["left_ankle"], SMPL_INDEX["left_foot"]
    src = {"left_ankle": 4, "left_foot": 5}
    ref_rot = np.stack([rot() for _ in range(6)])
    posed = {ankle: rot(), foot: rot()}
    inferred = {ankle: rot(), foot: rot()}
    out = with_hinge_twist(posed, inferred, ["left_ankle"], ref_rot, src)
    np.testing.assert_allclose(out[ankle], inferred[ankle])

    # the SMPL foot's local rotation in the reference pose is what the reference gave it
    def local(c):
        return (ref_rot[4] @ c[ankle]).T @ (ref_rot[5] @ c[foot])

    np.testing.assert_allclose(local(out), local(posed), atol=1e-12)
    assert rotation_angle(out[foot].T @ posed[foot]) > 1.0  # and it did turn
    # without the ankle among the hinged joints, nothing changes
    same = with_hinge_twist(posed, inferred, [], ref_rot, src)
    np.testing.assert_allclose(same[foot], posed[foot])
    np.testing.assert_allclose(same[ankle], posed[ankle])


def test_an_asf_rig_without_a_tpose_takes_the_pelvis_up_from_the_world(shared_data_root, rest):
    """The ASF root's children all start at the root, so no segment says where the pelvis's up
    points: it is the world's up (a clip's mean pelvis is upright), 14 deg off before on ASF."""
    motion = read_motion(shared_data_root / "cmu/asfamc/01/01_01.amc")
    contorted = reframe(motion, random_frames(len(motion.joint_names), seed=7), keep_reference=False)
    inferred = retarget(contorted, rest)
    assert inferred.reference == "infer"
    assert_same_poses(
        retarget(motion, rest),
        inferred,
        median_deg=6.0,
        p95_deg=7.0,
        joints=("pelvis", "left_hip", "right_hip", "left_ankle", "right_ankle"),
    )


def test_a_clip_lying_down_keeps_the_trunk_cue(shared_data_root, rest, monkeypatch):
    """The world's up stands for the pelvis's only in a mostly upright clip: the same ASF clip
    tilted 60 deg (the whole world pitched forwards) keeps the trunk's mean direction as the
    pelvis's up and imports as its T-pose import does, to within that cue's error (14 deg on
    the ASF trials; the world's up would be 60 deg off)."""
    from h4d.motion import rest_alignment

    motion = read_motion(shared_data_root / "cmu/asfamc/01/01_01.amc")
    tilt = axis_rotation("x", np.radians(60.0))
    rotations = motion.rotations.copy()
    rotations[:, 0] = tilt @ rotations[:, 0]
    tilted = dataclasses.replace(motion, rotations=rotations, root_translation=motion.root_translation @ tilt.T)
    contorted = reframe(tilted, random_frames(len(motion.joint_names), seed=8), keep_reference=False)
    trunk = ("pelvis", "left_hip", "right_hip")
    assert_same_poses(retarget(tilted, rest), retarget(contorted, rest), median_deg=20.0, p95_deg=25.0, joints=trunk)
    monkeypatch.setattr(rest_alignment, "UPRIGHT_DEG", 180.0)  # the world's up whatever the clip
    diff = pose_differences(retarget(tilted, rest), retarget(contorted, rest))
    assert np.median(diff[:, 0]) > 40.0
