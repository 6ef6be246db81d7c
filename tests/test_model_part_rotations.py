"""Joint rotations from per-point parts and canonical positions (h4d.model.part_rotations)."""

import pytest
import torch

from h4d.body.joints import SMPL_PARENTS
from h4d.body.lbs import batch_rigid_transform
from h4d.body.rotations import axis_angle_to_matrix
from h4d.model.part_rotations import part_rotations


def _rigid_parts(frames: int, per_part: int, seed: int = 0):
    """Canonical points of 24 rigid parts around their rest joints, posed exactly by SMPL's
    forward kinematics with random local rotations: -> points, canonical, labels, rotations."""
    g = torch.Generator().manual_seed(seed)
    rest_joints = torch.randn(24, 3, generator=g, dtype=torch.float64) * 0.3
    local = axis_angle_to_matrix(torch.randn(frames, 24, 3, generator=g, dtype=torch.float64) * 0.8)
    _, transforms = batch_rigid_transform(local, rest_joints.expand(frames, -1, -1), SMPL_PARENTS)
    labels = torch.arange(24).repeat_interleave(per_part)
    canonical = rest_joints[labels] + torch.randn(len(labels), 3, generator=g, dtype=torch.float64) * 0.05
    homogeneous = torch.cat([canonical, torch.ones(len(labels), 1, dtype=torch.float64)], -1)
    posed = torch.einsum("tnab,nb->tna", transforms[:, labels, :3], homogeneous)  # (T, N, 3)
    return posed, canonical.expand(frames, -1, -1), labels, local


def test_recovers_the_local_rotations_of_rigid_parts_exactly():
    points, canonical, labels, local = _rigid_parts(frames=3, per_part=20)
    weights = torch.nn.functional.one_hot(labels, 24).double().expand(3, -1, -1)
    fitted = part_rotations(points, canonical, weights, SMPL_PARENTS)
    assert fitted.shape == (3, 24, 3, 3) and fitted.dtype == torch.float64
    torch.testing.assert_close(fitted, local, atol=1e-4, rtol=0)


def test_a_turn_of_the_input_turns_only_the_root():
    points, canonical, labels, local = _rigid_parts(frames=1, per_part=20, seed=1)
    weights = torch.nn.functional.one_hot(labels, 24).double()[None]
    turn = axis_angle_to_matrix(torch.tensor([0.0, 2.0, 0.0], dtype=torch.float64))
    fitted = part_rotations(points @ turn.T, canonical, weights, SMPL_PARENTS)
    torch.testing.assert_close(fitted[0, 0], turn @ local[0, 0], atol=1e-4, rtol=0)
    torch.testing.assert_close(fitted[0, 1:], local[0, 1:], atol=1e-4, rtol=0)


def test_a_part_with_too_few_points_keeps_its_parents_rotation():
    points, canonical, labels, local = _rigid_parts(frames=1, per_part=20, seed=2)
    keep = labels != 18  # drop the left elbow's points: its local rotation becomes the identity
    weights = torch.nn.functional.one_hot(labels[keep], 24).double()[None]
    fitted = part_rotations(points[:, keep], canonical[:, keep], weights, SMPL_PARENTS)
    torch.testing.assert_close(fitted[0, 18], torch.eye(3, dtype=torch.float64))
    # its child (the wrist) is fitted on its own points, so its global rotation is still
    # right: the local one then takes the elbow's share
    torch.testing.assert_close(fitted[0, 20], local[0, 18] @ local[0, 20], atol=1e-4, rtol=0)
    torch.testing.assert_close(fitted[0, 17], local[0, 17], atol=1e-4, rtol=0)


def test_mismatched_shapes_are_refused():
    with pytest.raises(ValueError, match="do not fit"):
        part_rotations(torch.zeros(2, 5, 3), torch.zeros(2, 5, 3), torch.zeros(2, 4, 24), SMPL_PARENTS)
    with pytest.raises(ValueError, match="do not fit"):
        part_rotations(torch.zeros(2, 5, 3), torch.zeros(2, 5, 3), torch.zeros(2, 5, 23), SMPL_PARENTS)
