"""h4d.body.rotations against an independent implementation (scipy.spatial.transform), on
random rotations and on the cases each formula treats apart: tiny angles, half turns, the
four branches of the matrix-to-quaternion conversion, opposite directions."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation, Slerp

from h4d.body import rotations as R

RNG = np.random.default_rng(11)


def random_rotvecs(n: int) -> np.ndarray:
    """Axis-angle vectors with angles spread over (0, pi)."""
    axes = RNG.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return axes * RNG.uniform(0.05, np.pi - 0.05, (n, 1))


def half_turns_and_branches() -> np.ndarray:
    """Rotations near and at pi about each axis (each picks another quaternion branch), a
    generic near-pi one, and near-identity ones."""
    axes = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 2.0, -2.0]]) / np.array([[1], [1], [1], [3.0]])
    out = [axes * np.pi, axes * (np.pi - 1e-3), axes * 1e-4, axes * 0.7]
    return np.concatenate(out)


def test_axis_angle_to_matrix_equals_scipy_for_arrays_and_tensors():
    v = np.concatenate([random_rotvecs(200), half_turns_and_branches()])
    expected = Rotation.from_rotvec(v).as_matrix()
    got = R.axis_angle_to_matrix(v)
    assert isinstance(got, np.ndarray) and got.dtype == np.float64 and got.shape == (len(v), 3, 3)
    np.testing.assert_allclose(got, expected, atol=1e-12, rtol=0)
    got32 = R.axis_angle_to_matrix(torch.from_numpy(v).float())
    assert got32.dtype == torch.float32
    np.testing.assert_allclose(got32.numpy(), expected, atol=2e-6, rtol=0)
    batched = R.axis_angle_to_matrix(torch.from_numpy(v[:12]).reshape(3, 4, 3))
    assert batched.shape == (3, 4, 3, 3)
    np.testing.assert_allclose(batched.reshape(12, 3, 3).numpy(), expected[:12], atol=1e-12, rtol=0)


def test_axis_angle_to_matrix_near_zero_is_exact_and_has_the_exact_gradient():
    tiny = np.array([[1e-7, -2e-7, 3e-8], [0.0, 0.0, 0.0], [4e-7, 0, 0]])
    np.testing.assert_allclose(R.axis_angle_to_matrix(tiny), Rotation.from_rotvec(tiny).as_matrix(), atol=1e-15, rtol=0)
    # dR/dv at the identity is the skew generator of each axis
    zero = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    jac = torch.autograd.functional.jacobian(R.axis_angle_to_matrix, zero)  # (3, 3, 3)
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = 1.0
        np.testing.assert_allclose(jac[..., axis].numpy(), R._skew(e), atol=1e-12, rtol=0)
    v = torch.tensor([[0.3, -0.2, 0.5]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(R.axis_angle_to_matrix, (v,))


def test_matrix_to_quaternion_equals_scipy_on_every_branch():
    v = np.concatenate([random_rotvecs(200), half_turns_and_branches()])
    m = Rotation.from_rotvec(v).as_matrix()
    xyzw = Rotation.from_matrix(m).as_quat()
    expected = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    expected *= np.where(expected[:, :1] < 0, -1.0, 1.0)  # the w >= 0 representative
    got = R.matrix_to_quaternion(m)
    assert got.shape == (len(v), 4)
    # at exactly pi (w = 0) q and -q are both w >= 0: compare as rotations there
    half = np.abs(expected[:, 0]) < 1e-9
    np.testing.assert_allclose(got[~half], expected[~half], atol=1e-9, rtol=0)
    np.testing.assert_allclose(np.abs((got[half] * expected[half]).sum(1)), 1.0, atol=1e-9, rtol=0)
    assert (got[:, 0] >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-12, rtol=0)


def test_matrix_to_axis_angle_equals_scipy_with_angles_up_to_pi():
    v = np.concatenate([random_rotvecs(200), half_turns_and_branches()])
    m = Rotation.from_rotvec(v).as_matrix()
    got = R.matrix_to_axis_angle(m)
    angles = np.linalg.norm(got, axis=1)
    assert angles.max() <= np.pi + 1e-9
    # the vectors themselves wherever the angle is below pi (unique there)
    below = np.linalg.norm(v, axis=1) < np.pi - 1e-6
    np.testing.assert_allclose(got[below], v[below], atol=1e-7, rtol=0)
    np.testing.assert_allclose(Rotation.from_rotvec(got).as_matrix(), m, atol=1e-7, rtol=0)
    tensor = R.matrix_to_axis_angle(torch.from_numpy(m[:5]))
    assert isinstance(tensor, torch.Tensor)
    np.testing.assert_allclose(tensor.numpy(), got[:5], atol=1e-12, rtol=0)


def test_quaternion_to_axis_angle_takes_either_sign_and_tiny_angles():
    v = np.concatenate([random_rotvecs(50), [[2e-7, 0.0, -1e-7], [0.0, 0.0, 0.0]]])
    xyzw = Rotation.from_rotvec(v).as_quat()
    q = torch.from_numpy(np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1))
    np.testing.assert_allclose(R.quaternion_to_axis_angle(q).numpy(), v, atol=1e-9, rtol=0)
    np.testing.assert_allclose(R.quaternion_to_axis_angle(-q).numpy(), v, atol=1e-9, rtol=0)  # -q: the same rotation


def test_rotation_6d_is_gram_schmidt_of_two_columns():
    m = Rotation.from_rotvec(random_rotvecs(20)).as_matrix()
    six = torch.from_numpy(np.concatenate([m[:, :, 0], m[:, :, 1]], axis=1))
    np.testing.assert_allclose(R.rotation_6d_to_matrix(six).numpy(), m, atol=1e-12, rtol=0)
    a = RNG.normal(size=(20, 6))  # not orthonormal: Gram-Schmidt by hand
    b1 = a[:, :3] / np.linalg.norm(a[:, :3], axis=1, keepdims=True)
    b2 = a[:, 3:] - (b1 * a[:, 3:]).sum(1, keepdims=True) * b1
    b2 /= np.linalg.norm(b2, axis=1, keepdims=True)
    expected = np.stack([b1, b2, np.cross(b1, b2)], axis=-1)
    np.testing.assert_allclose(R.rotation_6d_to_matrix(torch.from_numpy(a)).numpy(), expected, atol=1e-12, rtol=0)


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_axis_rotation_and_yaw_equal_scipy(axis):
    angles = RNG.uniform(-4, 4, (3, 5))
    expected = Rotation.from_euler(axis, angles.ravel()[:, None]).as_matrix().reshape(3, 5, 3, 3)
    np.testing.assert_allclose(R.axis_rotation(axis, angles), expected, atol=1e-12, rtol=0)
    if axis == "y":
        got = R.yaw_matrices(torch.from_numpy(angles.ravel()))
        np.testing.assert_allclose(got.numpy(), expected.reshape(15, 3, 3), atol=1e-12, rtol=0)


def test_axis_rotation_names_an_unknown_axis():
    with pytest.raises(ValueError, match="unknown axis 'w'"):
        R.axis_rotation("w", np.zeros(2))


@pytest.mark.parametrize("order", ["zxy", "XYZ", "yzx", "zy"])
def test_euler_angles_are_intrinsic_like_bvh(order):
    angles = RNG.uniform(-170, 170, (7, len(order)))
    expected = Rotation.from_euler(order.upper(), angles, degrees=True).as_matrix()  # upper case: intrinsic
    np.testing.assert_allclose(R.euler_to_matrix(angles, order), expected, atol=1e-12, rtol=0)


def test_rotation_between_is_the_smallest_rotation_onto_the_target():
    u, v = RNG.normal(size=(100, 3)), RNG.normal(size=(100, 3))
    rot = R.rotation_between(u, v)
    un, vn = u / np.linalg.norm(u, axis=1, keepdims=True), v / np.linalg.norm(v, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rot, un), vn, atol=1e-12, rtol=0)
    np.testing.assert_allclose(
        np.einsum("nij,nkj->nik", rot, rot), np.broadcast_to(np.eye(3), (100, 3, 3)), atol=1e-12, rtol=0
    )
    # smallest: its angle is the angle between the two directions
    np.testing.assert_allclose(R.rotation_angle(rot), R.angle_between(u, v), atol=1e-7, rtol=0)
    same = R.rotation_between(u[:3], 2.5 * u[:3])
    np.testing.assert_allclose(same, np.broadcast_to(np.eye(3), (3, 3, 3)), atol=1e-12, rtol=0)


@pytest.mark.parametrize("u", [[1.0, 0, 0], [0, 1.0, 0], [0.3, -0.5, 0.8]])
def test_rotation_between_opposite_directions_is_a_half_turn(u):
    u = np.array([u])
    rot = R.rotation_between(u, -3.0 * u)[0]
    un = u[0] / np.linalg.norm(u[0])
    np.testing.assert_allclose(rot @ un, -un, atol=1e-12, rtol=0)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12, rtol=0)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)
    assert R.rotation_angle(rot) == pytest.approx(180.0, abs=1e-6)


def test_kabsch_recovers_a_rotation_and_never_reflects():
    true = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
    s = RNG.normal(size=(6, 3))
    t = (true @ s.T).T * RNG.uniform(0.5, 2.0, (6, 1))  # directions only: lengths do not matter
    np.testing.assert_allclose(R.kabsch(s, t), true, atol=1e-12, rtol=0)
    noisy = t + RNG.normal(0, 0.05, t.shape)
    tn = noisy / np.linalg.norm(noisy, axis=1, keepdims=True)
    sn = s / np.linalg.norm(s, axis=1, keepdims=True)
    reference, _ = Rotation.align_vectors(tn, sn)  # minimises sum |t - R s|^2
    np.testing.assert_allclose(R.kabsch(s, noisy), reference.as_matrix(), atol=1e-9, rtol=0)
    mirrored = s * np.array([-1.0, 1, 1])  # a reflection fits best: the answer stays a rotation
    fit = R.kabsch(s, mirrored)
    assert np.linalg.det(fit) == pytest.approx(1.0, abs=1e-12)
    reference, _ = Rotation.align_vectors(mirrored / np.linalg.norm(mirrored, axis=1, keepdims=True), sn)
    np.testing.assert_allclose(fit, reference.as_matrix(), atol=1e-9, rtol=0)
    one = R.kabsch(s[:1], t[:1])
    np.testing.assert_allclose(one, R.rotation_between(s[0], t[0]), atol=1e-12, rtol=0)


def test_angles_between_vectors_and_of_rotations():
    a, b = np.array([[2.0, 0, 0], [0, 3, 0], [1, 1, 0]]), np.array([[0, 5.0, 0], [0, -1, 0], [1, 1, 0]])
    np.testing.assert_allclose(
        R.angle_between(a, b), [90.0, 180.0, 0.0], atol=1e-5
    )  # arccos near 1: ~sqrt(eps, rtol=0)
    v = random_rotvecs(50)
    expected = np.degrees(np.linalg.norm(v, axis=1))
    np.testing.assert_allclose(R.rotation_angle(Rotation.from_rotvec(v).as_matrix()), expected, atol=1e-6, rtol=0)


def test_quaternion_to_matrix_equals_scipy_at_any_norm():
    q = RNG.normal(size=(40, 4)) * RNG.uniform(0.1, 5, (40, 1))
    expected = Rotation.from_quat(np.concatenate([q[:, 1:], q[:, :1]], axis=1)).as_matrix()
    np.testing.assert_allclose(R.quaternion_to_matrix(q), expected, atol=1e-12, rtol=0)


def test_slerp_equals_scipy_and_takes_the_short_way():
    ends = Rotation.from_rotvec(random_rotvecs(2))
    times = np.linspace(0, 1, 9)
    reference = Slerp([0.0, 1.0], ends)(times).as_matrix()
    xyzw = ends.as_quat()
    wxyz = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    q0, q1 = np.broadcast_to(wxyz[0], (9, 4)), np.broadcast_to(wxyz[1], (9, 4))
    for flipped in (q1, -q1):  # -q1 is the same end rotation: the same path
        got = R.quaternion_to_matrix(R.slerp(q0, flipped, times))
        np.testing.assert_allclose(got, reference, atol=1e-9, rtol=0)
    # constant angular speed: each step turns by the same angle
    steps = [R.rotation_angle(reference[i].T @ reference[i + 1]) for i in range(8)]
    np.testing.assert_allclose(steps, steps[0], atol=1e-6, rtol=0)
    # nearly equal ends (sin theta < 1e-6): the normalised linear blend
    a, b = np.array([[1.0, 0, 0, 0]]), np.array([[1.0, 4e-7, 0, 0]]) / np.linalg.norm([1.0, 4e-7, 0, 0])
    blend = 0.75 * a + 0.25 * b
    np.testing.assert_allclose(R.slerp(a, b, np.array([0.25])), blend / np.linalg.norm(blend), atol=1e-15, rtol=0)


def test_unwrap_makes_a_turn_through_pi_continuous():
    angles = np.linspace(2.5, 4.0, 16)  # a joint turning through pi about one axis
    axis = np.array([0.0, 0.6, 0.8])
    true = angles[:, None] * axis
    wrapped = R.matrix_to_axis_angle(Rotation.from_rotvec(true).as_matrix())  # jumps to the antipode past pi
    assert np.abs(np.diff(wrapped, axis=0)).max() > 1.0
    got = R.unwrap_axis_angle(wrapped)
    np.testing.assert_allclose(got, true, atol=1e-7, rtol=0)
    np.testing.assert_allclose(
        Rotation.from_rotvec(got).as_matrix(), Rotation.from_rotvec(true).as_matrix(), atol=1e-7, rtol=0
    )
    # an identity frame in the middle carries on along the previous frame's axis
    with_rest = np.stack([axis * 1.0, np.zeros(3), axis * (1.0 - 2 * np.pi)])
    np.testing.assert_allclose(
        R.unwrap_axis_angle(with_rest), [axis * 1.0, np.zeros(3), axis * 1.0], atol=1e-12, rtol=0
    )
    t = R.unwrap_axis_angle(torch.from_numpy(wrapped))
    assert isinstance(t, torch.Tensor)
    np.testing.assert_allclose(t.numpy(), true, atol=1e-7, rtol=0)


def test_canonical_window_wraps_frame_zero_and_keeps_the_rest_continuous():
    axis = np.array([0.0, 0.6, 0.8])
    angles = np.linspace(2 * np.pi + 0.5, 2 * np.pi + 3.5, 30)  # frame 0 at 2 pi + 0.5: the rotation of 0.5
    poses = np.zeros((30, 72), np.float32)
    poses[:, 3:6] = angles[:, None] * axis
    poses[:, 0:3] = np.array([0.1, -0.2, 0.3])
    got = R.canonical_window(poses)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got[:, 3:6], (angles - 2 * np.pi)[:, None] * axis, atol=1e-5, rtol=0)
    np.testing.assert_allclose(got[:, 0:3], poses[:, 0:3], atol=1e-7, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(got.reshape(30, 24, 3)[0], axis=-1).max(), 0.5, atol=1e-5, rtol=0)
    batched = R.canonical_window(torch.from_numpy(np.stack([poses, poses])))
    np.testing.assert_allclose(batched[1].numpy(), got, atol=1e-6, rtol=0)


# ---- the cases that mutation testing showed untested (docs/notes/mutation.md) ----


def test_batched_inputs_equal_the_flat_ones():
    """Leading dimensions (3, 4): every function works on the last axes only (a leading 3 also
    catches an axis picked by its size)."""
    v = random_rotvecs(12)
    m = Rotation.from_rotvec(v).as_matrix()
    q = R.matrix_to_quaternion(m)
    cases = {
        "axis_angle_to_matrix": (R.axis_angle_to_matrix, v),
        "matrix_to_axis_angle": (R.matrix_to_axis_angle, m),
        "matrix_to_quaternion": (R.matrix_to_quaternion, m),
        "quaternion_to_axis_angle": (lambda x: R.quaternion_to_axis_angle(torch.from_numpy(x)).numpy(), q),
        "rotation_6d_to_matrix": (
            lambda x: R.rotation_6d_to_matrix(torch.from_numpy(x)).numpy(),
            RNG.normal(size=(12, 6)),
        ),
        "euler_to_matrix": (lambda x: R.euler_to_matrix(x, "zxy"), RNG.uniform(-90, 90, (12, 3))),
        "quaternion_to_matrix": (R.quaternion_to_matrix, RNG.normal(size=(12, 4))),
        "rotation_angle": (R.rotation_angle, m),
        "angle_between": (lambda x: R.angle_between(x[..., :3], x[..., 3:]), RNG.normal(size=(12, 6))),
    }
    for name, (function, flat) in cases.items():
        expected = function(flat)
        batched = function(flat.reshape(3, 4, *flat.shape[1:]))
        assert batched.shape == (3, 4, *expected.shape[1:]), name
        np.testing.assert_allclose(batched.reshape(expected.shape), expected, atol=1e-12, rtol=0, err_msg=name)
    q1 = R.matrix_to_quaternion(Rotation.from_rotvec(random_rotvecs(12)).as_matrix())
    t = RNG.uniform(0, 1, 12)
    np.testing.assert_allclose(
        R.slerp(q.reshape(3, 4, 4), q1.reshape(3, 4, 4), t.reshape(3, 4)).reshape(12, 4),
        R.slerp(q, q1, t),
        atol=1e-12,
        rtol=0,
    )
    # unwrapping (T, joints, 3) is unwrapping each joint on its own
    angles = np.linspace(2.5, 7.0, 20)[:, None, None] * np.array([[0.0, 0.6, 0.8], [0.8, 0.0, -0.6], [1.0, 0, 0]])
    wrapped = R.matrix_to_axis_angle(Rotation.from_rotvec(angles.reshape(-1, 3)).as_matrix()).reshape(20, 3, 3)
    together = R.unwrap_axis_angle(wrapped)
    for joint in range(3):
        np.testing.assert_allclose(together[:, joint], R.unwrap_axis_angle(wrapped[:, joint]), atol=1e-12, rtol=0)
        np.testing.assert_allclose(together[:, joint], angles[:, joint], atol=1e-7, rtol=0)


def test_numpy_inputs_of_any_float_type_are_computed_in_float64():
    v32 = random_rotvecs(20).astype(np.float32)
    got = R.axis_angle_to_matrix(v32)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, Rotation.from_rotvec(v32.astype(np.float64)).as_matrix(), atol=1e-14, rtol=0)
    angles32 = RNG.uniform(-170, 170, (20, 3)).astype(np.float32)
    euler = R.euler_to_matrix(angles32, "zxy")
    assert euler.dtype == np.float64
    expected = Rotation.from_euler("ZXY", angles32.astype(np.float64), degrees=True).as_matrix()
    np.testing.assert_allclose(euler, expected, atol=1e-14, rtol=0)


def _a_unit_vector_whose_dot_rounds_above_one() -> np.ndarray:
    rng = np.random.default_rng(5)
    for _ in range(10_000):
        a = rng.normal(size=4)
        a /= np.linalg.norm(a)
        if np.sum(a[:3] / np.linalg.norm(a[:3]) * (a[:3] / np.linalg.norm(a[:3]))) > 1.0 and np.sum(a * a) > 1.0:
            return a
    raise AssertionError("no such vector drawn")


def test_rounding_past_one_gives_exact_angles_not_nan():
    a = _a_unit_vector_whose_dot_rounds_above_one()
    v = a[:3] / np.linalg.norm(a[:3])
    assert R.angle_between(v, v) == 0.0 and R.angle_between(v, -v) == 180.0
    up = np.nextafter(1.0, 2.0)
    assert R.rotation_angle(np.diag([up, up, up])) == 0.0  # trace just above 3
    assert R.rotation_angle(np.diag([up, -up, -up])) == 180.0  # trace just below -1
    # slerp between a quaternion and itself: no angle, no division by its zero sine
    out = R.slerp(a[None], a[None], np.array([0.3]))
    np.testing.assert_allclose(out[0], a, atol=1e-15, rtol=0)


def test_slerp_quaternions_equal_scipy_directly():
    ends = Rotation.from_rotvec(random_rotvecs(2))
    times = np.linspace(0, 1, 7)
    xyzw = Slerp([0.0, 1.0], ends)(times).as_quat()
    expected = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    ends_xyzw = ends.as_quat()
    wxyz = np.concatenate([ends_xyzw[:, 3:], ends_xyzw[:, :3]], axis=1)
    got = R.slerp(np.broadcast_to(wxyz[0], (7, 4)), np.broadcast_to(wxyz[1], (7, 4)), times)
    got *= np.sign((got * expected).sum(1, keepdims=True))  # q and -q: the same rotation
    np.testing.assert_allclose(got, expected, atol=1e-12, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-15, rtol=0)


def test_several_opposite_pairs_at_once_and_no_warnings():
    import warnings

    u = np.array([[1.0, 0, 0], [0, 2.0, 0], [0.3, -0.5, 0.8], [0.0, 0.0, 1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by 1 + cos = 0 on the way
        rot = R.rotation_between(u, -u)
    un = u / np.linalg.norm(u, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rot, un), -un, atol=1e-12, rtol=0)
    np.testing.assert_allclose(
        np.einsum("nij,nkj->nik", rot, rot), np.broadcast_to(np.eye(3), (4, 3, 3)), atol=1e-12, rtol=0
    )


def test_unwrap_follows_a_moving_axis_past_four_pi_and_through_the_identity():
    # the axis precesses while the angle grows to 13 rad (beyond 4 pi): consecutive axes differ
    t = np.linspace(0, 1, 60)
    angles = 2.5 + 10.5 * t
    axes = np.stack([np.sin(0.4 * t), np.cos(0.4 * t) * 0.6, np.cos(0.4 * t) * 0.8], axis=1)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    true = angles[:, None] * axes
    wrapped = R.matrix_to_axis_angle(Rotation.from_rotvec(true).as_matrix())
    np.testing.assert_allclose(R.unwrap_axis_angle(wrapped), true, atol=1e-6, rtol=0)
    # a turn that reaches a full 2 pi: the identity frame continues as 2 pi along the axis
    axis = np.array([0.6, 0.0, 0.8])
    seq = np.stack([axis * 5.0, axis * 5.8, np.zeros(3)])
    np.testing.assert_allclose(R.unwrap_axis_angle(seq)[2], axis * 2 * np.pi, atol=1e-12, rtol=0)


def test_canonical_window_with_a_generic_axis():
    axis = np.array([0.48, 0.6, 0.64])
    axis /= np.linalg.norm(axis)
    angles = np.linspace(2 * np.pi + 0.5, 2 * np.pi + 3.5, 30)
    poses = np.zeros((30, 72))
    poses[:, 6:9] = angles[:, None] * axis
    got = R.canonical_window(poses)
    np.testing.assert_allclose(got[:, 6:9], (angles - 2 * np.pi)[:, None] * axis, atol=1e-9, rtol=0)
    np.testing.assert_allclose(np.delete(got, [6, 7, 8], axis=1), 0.0, atol=0, rtol=0)


def test_an_identity_frame_continues_each_joint_along_its_own_previous_axis():
    # joint 0 had turned 6 rad about z; an identity frame after it is the full turn 2 pi z (the
    # representative nearest the previous frame), judged per joint, not over all joints at once
    from h4d.body.rotations import unwrap_axis_angle

    sequence = np.array([[[0.0, 0.0, 6.0], [0.5, 0.0, 0.0]], [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]]])
    np.testing.assert_allclose(
        unwrap_axis_angle(sequence)[1], [[0.0, 0.0, 2 * np.pi], [0.5, 0.0, 0.0]], rtol=0, atol=1e-12
    )


def test_the_angle_of_a_half_turn_survives_a_trace_rounded_below_minus_one():
    from h4d.body.rotations import rotation_angle

    axes = np.random.default_rng(0).normal(size=(2000, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    matrices = R.axis_angle_to_matrix(np.pi * axes)
    assert ((np.trace(matrices, axis1=-2, axis2=-1) - 1) / 2 < -1).any()  # the case this guards
    np.testing.assert_allclose(rotation_angle(matrices), 180.0, rtol=0, atol=1e-5)
