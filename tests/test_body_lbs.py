"""Rotations and skinning in h4d.body.lbs against independent references."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from h4d.body.lbs import batch_rigid_transform, skin_vertices
from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_axis_angle_matches_scipy(dtype):
    rng = np.random.default_rng(0)
    aa = rng.normal(0, 1.2, (200, 3))
    ours = axis_angle_to_matrix(torch.tensor(aa, dtype=dtype)).double().numpy()
    ref = Rotation.from_rotvec(aa).as_matrix()
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    assert np.abs(ours - ref).max() < tol


def test_matrix_to_axis_angle_roundtrip_including_pi():
    rng = np.random.default_rng(1)
    axes = rng.normal(size=(100, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, math.pi, 96), [0.0, 1e-7, math.pi - 1e-6, math.pi]])
    aa = torch.tensor(axes * angles[:, None])
    back = matrix_to_axis_angle(axis_angle_to_matrix(aa))
    # compare as rotations (axis-angle is ambiguous at pi)
    err = (axis_angle_to_matrix(back) - axis_angle_to_matrix(aa)).abs().max()
    assert err < 1e-9
    assert (back.norm(dim=-1) <= math.pi + 1e-9).all()


def test_gradient_at_identity_is_exact():
    aa = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    v = torch.tensor([0.3, -0.2, 0.5], dtype=torch.float64)
    (axis_angle_to_matrix(aa) @ v).sum().backward()
    # d(R v)/d(aa) at 0 is -[v]_x, so the gradient of the sum is cross(v, 1) (column sums)
    expected = torch.linalg.cross(v, torch.ones(3, dtype=torch.float64))
    assert torch.allclose(aa.grad, expected, atol=1e-12)


def test_forward_kinematics_two_bone_chain():
    # root at origin, child joint 1 m up the Y axis; rotate the root 90 deg about Z
    joints = torch.tensor([[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]]], dtype=torch.float64)
    rot = torch.zeros(1, 3, 3, dtype=torch.float64)
    rot[0, 0, 2] = math.pi / 2
    rot[0, 1, 2] = math.pi / 2  # child turns another 90 deg
    posed, transforms = batch_rigid_transform(axis_angle_to_matrix(rot), joints, [-1, 0, 1])
    assert torch.allclose(posed[0, 1], torch.tensor([-1.0, 0.0, 0.0], dtype=torch.float64), atol=1e-12)
    assert torch.allclose(posed[0, 2], torch.tensor([-1.0, -1.0, 0.0], dtype=torch.float64), atol=1e-12)
    # a vertex rigidly on bone 1, halfway to joint 2, goes halfway to posed joint 2
    verts = torch.tensor([[[0.0, 1.5, 0.0]]], dtype=torch.float64)
    weights = torch.tensor([[0.0, 1.0, 0.0]], dtype=torch.float64)
    out = skin_vertices(verts, weights, transforms)
    assert torch.allclose(out[0, 0], torch.tensor([-1.0, -0.5, 0.0], dtype=torch.float64), atol=1e-12)


def test_forward_kinematics_of_a_hand_computed_arm():
    """Shoulder at (0, 1, 0) turned 90 deg about +Z, elbow 0.3 m along +X turned 90 deg about
    +Z again, wrist 0.2 m along +X: the elbow goes to (0, 1.3, 0), the wrist to (-0.2, 1.3, 0)."""
    from h4d.body.lbs import forward_kinematics

    quarter = axis_angle_to_matrix(torch.tensor([0.0, 0.0, torch.pi / 2]))
    rotations = torch.stack([quarter, quarter, torch.eye(3)])[None]
    offsets = torch.tensor([[[0.0, 1.0, 0.0], [0.3, 0.0, 0.0], [0.2, 0.0, 0.0]]])
    world_rot, world_pos = forward_kinematics(rotations, offsets, [-1, 0, 1], torch.tensor([[1.0, 0.0, 0.0]]))
    expected = torch.tensor([[1.0, 1.0, 0.0], [1.0, 1.3, 0.0], [0.8, 1.3, 0.0]])
    torch.testing.assert_close(world_pos[0], expected, atol=1e-6, rtol=0)
    torch.testing.assert_close(world_rot[0, 2], quarter @ quarter, atol=1e-6, rtol=0)
    # only the needed chain is computed; the rest stays zero
    _, partial = forward_kinematics(rotations, offsets, [-1, 0, 1], needed=[1])
    assert torch.count_nonzero(partial[0, 2]) == 0 and torch.allclose(
        partial[0, 1], expected[1] - torch.tensor([1.0, 0, 0])
    )


def _skinning_case(dtype, batch=3, vertices=40, joints=5, seed=0):
    from h4d.body.rotations import axis_angle_to_matrix

    g = torch.Generator().manual_seed(seed)
    rest = torch.randn(1, vertices, 3, generator=g, dtype=dtype)
    weights = torch.rand(vertices, joints, generator=g, dtype=dtype)
    weights = weights / weights.sum(1, keepdim=True)
    rotations = axis_angle_to_matrix(torch.randn(batch, joints, 3, generator=g, dtype=dtype))
    transforms = torch.zeros(batch, joints, 4, 4, dtype=dtype)
    transforms[..., :3, :3] = rotations
    transforms[..., :3, 3] = torch.randn(batch, joints, 3, generator=g, dtype=dtype)
    transforms[..., 3, 3] = 1
    return rest, weights, transforms


def _skinning_reference(rest, weights, transforms):
    """A plain loop: v' = sum_j w_vj (R_j v + t_j), one vertex and pose at a time."""
    out = torch.zeros(transforms.shape[0], rest.shape[1], 3, dtype=rest.dtype)
    for b in range(transforms.shape[0]):
        for v in range(rest.shape[1]):
            for j in range(weights.shape[1]):
                out[b, v] += weights[v, j] * (transforms[b, j, :3, :3] @ rest[0, v] + transforms[b, j, :3, 3])
    return out


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_gradient_path_of_skinning_equals_the_no_grad_path_and_a_loop(dtype):
    from h4d.body.lbs import skin_vertices

    rest, weights, transforms = _skinning_case(dtype)
    reference = _skinning_reference(rest, weights, transforms)
    with torch.no_grad():
        planes = skin_vertices(rest, weights, transforms)  # coordinate-plane kernel
    grad_path = skin_vertices(rest.clone().requires_grad_(True), weights, transforms)  # batch-major kernel
    assert grad_path.requires_grad
    tol = 1e-12 if dtype == torch.float64 else 1e-5
    assert torch.allclose(planes, reference, atol=tol)
    assert torch.allclose(grad_path.detach(), reference, atol=tol)
    # per-batch rest vertices (B, V, 3) too
    own_rest = rest.expand(3, -1, -1) + 0.1 * torch.arange(3, dtype=dtype)[:, None, None]
    own = skin_vertices(own_rest.clone().requires_grad_(True), weights, transforms).detach()
    assert torch.allclose(
        own,
        torch.stack([_skinning_reference(own_rest[b : b + 1], weights, transforms[b : b + 1])[0] for b in range(3)]),
        atol=tol,
    )


def test_skinning_gradients_pass_gradcheck():
    from h4d.body.lbs import skin_vertices

    rest, weights, transforms = _skinning_case(torch.float64, batch=2, vertices=6, joints=3)
    rest = rest.requires_grad_(True)
    weights = weights.requires_grad_(True)
    transforms = transforms.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda r, w, t: skin_vertices(r, w, t), (rest, weights, transforms))


def test_body_gradients_pass_gradcheck_through_kinematics_and_skinning(toy_body):
    """Pose, shape and offsets gradients of the whole body (FK + blend shapes + LBS), float64."""
    from h4d.body.model import BodyModel
    from conftest import make_toy_body_arrays

    body = BodyModel(make_toy_body_arrays(), name="toy64", dtype=torch.float64)
    g = torch.Generator().manual_seed(3)
    betas = torch.randn(1, 10, generator=g, dtype=torch.float64).requires_grad_(True)
    poses = (0.4 * torch.randn(1, 2, 72, generator=g, dtype=torch.float64)).requires_grad_(True)
    ids = torch.arange(0, body.num_vertices, 17)

    def posed(b, p):
        out = body.forward_sequence(b, p, vertex_ids=ids)
        return out.vertices, out.joints

    assert torch.autograd.gradcheck(posed, (betas, poses))


def test_rigid_transforms_are_homogeneous_and_move_each_joint_to_its_posed_place():
    """batch_rigid_transform's skinning transforms are (B, J, 4, 4) with the bottom row
    (0, 0, 0, 1) (the glTF export and the offset inversion use the whole matrix), and each
    maps its joint's rest position to the posed one."""
    from h4d.body.lbs import batch_rigid_transform

    g = torch.Generator().manual_seed(3)
    rotations = axis_angle_to_matrix(torch.randn(2, 3, 3, generator=g, dtype=torch.float64))
    joints = torch.tensor([[[0.0, 1.0, 0.0], [0.3, 1.0, 0.0], [0.5, 1.0, 0.0]]], dtype=torch.float64).expand(2, -1, -1)
    posed, transforms = batch_rigid_transform(rotations, joints, [-1, 0, 1])
    assert transforms.shape == (2, 3, 4, 4)
    torch.testing.assert_close(
        transforms[..., 3, :], torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64).expand(2, 3, 4)
    )
    rest = torch.cat([joints, torch.ones(2, 3, 1, dtype=torch.float64)], -1)[..., None]
    torch.testing.assert_close((transforms @ rest)[..., :3, 0], posed, atol=1e-12, rtol=0)


def test_forward_kinematics_skips_a_branch_that_is_not_needed():
    """needed=[2] on a root with two children (1 and 2): joint 1 is skipped (zeros) and joint 2,
    after it, is still computed."""
    from h4d.body.lbs import forward_kinematics

    rotations = torch.eye(3).expand(1, 3, 3, 3)
    offsets = torch.tensor([[[0.0, 1.0, 0.0], [0.2, 0.0, 0.0], [-0.2, 0.0, 0.0]]])
    world_rot, world_pos = forward_kinematics(rotations, offsets, [-1, 0, 0], needed=[2])
    assert world_pos.shape == (1, 3, 3) and world_rot.shape == (1, 3, 3, 3)
    assert torch.count_nonzero(world_pos[0, 1]) == 0
    torch.testing.assert_close(world_pos[0, 2], torch.tensor([-0.2, 1.0, 0.0]))


def test_apply_blended_equals_a_matmul_for_several_points_per_vertex():
    """(V, 3, 4, N) blended transforms on (3, V, N) coordinate planes, N = 5 (not 3)."""
    from h4d.body.lbs import apply_blended

    g = torch.Generator().manual_seed(2)
    blended = torch.randn(4, 3, 4, 5, generator=g, dtype=torch.float64)
    planes = torch.randn(3, 4, 5, generator=g, dtype=torch.float64)
    points = planes.permute(1, 2, 0)  # (V, N, 3)
    rotation, translation = (
        blended[:, :, :3].permute(0, 3, 1, 2),
        blended[:, :, 3].permute(0, 2, 1),
    )  # (V, N, 3, 3), (V, N, 3)
    expected = (rotation @ points[..., None])[..., 0] + translation
    torch.testing.assert_close(apply_blended(blended, planes).permute(1, 2, 0), expected)
    torch.testing.assert_close(apply_blended(blended, planes, translate=False).permute(1, 2, 0), expected - translation)
