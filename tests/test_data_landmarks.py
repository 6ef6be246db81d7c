"""h4d.data.landmarks: the surface landmarks are distinct, on their parts, off the bone."""

import torch

from h4d.body.joints import NUM_JOINTS
from h4d.body.model import BodyModel
from h4d.data.correspondences import pose_part_ids
from h4d.data.landmarks import LANDMARK_NAMES, NUM_LANDMARKS, landmarks, surface_landmark_ids


def test_open_smpl_landmarks_are_distinct_and_on_their_parts():
    body = BodyModel.load("open-smpl")
    ids = surface_landmark_ids(body)
    assert len(ids) + NUM_JOINTS == NUM_LANDMARKS == len(LANDMARK_NAMES) == 93
    assert len(set(ids.tolist())) == len(ids)
    assert torch.equal(ids[:21], body.keypoint_vertex_ids)  # the evaluation's vertex keypoints first
    parts = pose_part_ids(body.segmentation, body.parents, body.keypoint_joint_ids)
    assert torch.equal(parts[ids[21:]], torch.arange(NUM_JOINTS).repeat_interleave(2))
    assert torch.equal(surface_landmark_ids(body), ids)  # deterministic


def test_markers_sit_off_the_bone_in_front_and_to_the_side():
    body = BodyModel.load("open-smpl")
    ids = surface_landmark_ids(body)
    template, joints = body.v_template, body.rest_joints()[0]
    markers = template[ids[21:]].reshape(NUM_JOINTS, 2, 3)
    # front markers: in front of their joint (+Z) for the trunk and the limbs hanging from it
    for joint in (0, 3, 6, 9, 1, 2, 4, 5, 16, 17, 18, 19):
        assert markers[joint, 0, 2] > joints[joint, 2] + 0.02, joint
    # side markers of the legs point outwards: left (+X) leg's to +X, right leg's to -X
    for left, right in ((1, 2), (4, 5), (7, 8)):
        assert markers[left, 1, 0] > joints[left, 0] + 0.02
        assert markers[right, 1, 0] < joints[right, 0] - 0.02


def test_landmarks_gathers_joints_then_vertices():
    joints = torch.randn(2, 5, 24, 3)
    vertices = torch.randn(2, 5, 100, 3)
    ids = torch.tensor([3, 7, 99])
    out = landmarks(joints, vertices, ids)
    assert out.shape == (2, 5, 27, 3)
    assert torch.equal(out[..., :24, :], joints) and torch.equal(out[..., 24:, :], vertices[..., ids, :])
