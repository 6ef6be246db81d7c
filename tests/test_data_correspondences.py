"""Per-point part and canonical-position targets (h4d.data.correspondences)."""

import torch

from h4d.body.joints import SMPL_PARENTS
from h4d.data.correspondences import point_correspondences, pose_part_ids
from h4d.geometry.sampling import SurfaceSamples, sample_surface_full


def test_parts_beyond_the_pose_joints_count_as_their_nearest_listed_ancestor():
    # SMPL-H-like: the body's 22 joints, then a left finger chain 22-23 and a right 24-25,
    # a second right finger 26; the pose's hands are the finger roots 22 and 24
    parents = list(SMPL_PARENTS[:22]) + [20, 22, 21, 24, 21]
    pose_joints = list(range(22)) + [22, 24]
    segmentation = torch.tensor([0, 21, 22, 23, 24, 25, 26])
    mapped = pose_part_ids(segmentation, parents, pose_joints)
    assert mapped.tolist() == [0, 21, 22, 22, 23, 23, 21]
    assert pose_part_ids(torch.arange(24), SMPL_PARENTS, list(range(24))).tolist() == list(range(24))


def test_a_point_takes_its_nearest_corners_part_and_its_template_position():
    template = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    faces = torch.tensor([[0, 1, 2]])
    part_ids = torch.tensor([3, 5, 7])
    bary = torch.tensor([[[0.1, 0.7, 0.2], [0.2, 0.2, 0.6]]])
    posed = template * 2.0 + 1.0  # the posed mesh plays no role in either target
    samples = SurfaceSamples(
        points=(posed[None] * bary[..., None]).sum(-2), face_ids=torch.zeros(1, 2, dtype=torch.long), barycentrics=bary
    )
    parts, canonical = point_correspondences(samples, faces, part_ids, template)
    assert parts.tolist() == [[5, 7]]
    torch.testing.assert_close(canonical, torch.tensor([[[0.7, 0.2, 0.0], [0.2, 0.6, 0.0]]]))


def test_targets_of_the_toy_body_match_its_parts(toy_body):
    samples = sample_surface_full(toy_body.v_template[None], toy_body.faces, 500, torch.Generator().manual_seed(0))
    parts, canonical = point_correspondences(samples, toy_body.faces, toy_body.segmentation, toy_body.v_template)
    torch.testing.assert_close(canonical, samples.points)  # sampled on the template itself
    # every toy part is a small cube around its joint: the point lies in its part's cube
    from conftest import _TOY_JOINTS

    centres = torch.tensor(_TOY_JOINTS, dtype=torch.float32)[parts[0]]
    assert (samples.points[0] - centres).abs().max() <= 0.04 + 1e-6
