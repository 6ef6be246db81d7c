"""PA-MPJPE and acceleration metrics against constructed cases with known answers."""

import math

import pytest
import torch

from h4d.body.rotations import axis_angle_to_matrix
from h4d.eval.metrics import acceleration_error_mm, acceleration_mm, pa_mpjpe_mm, procrustes_align


def test_procrustes_undoes_a_similarity_transform():
    g = torch.Generator().manual_seed(0)
    target = torch.randn(2, 5, 45, 3, generator=g, dtype=torch.float64)
    rotation = axis_angle_to_matrix(torch.randn(2, 5, 3, generator=g, dtype=torch.float64))
    moved = 1.7 * target @ rotation.transpose(-1, -2) + torch.tensor([0.3, -1.0, 2.0], dtype=torch.float64)
    assert torch.allclose(procrustes_align(moved, target), target, atol=1e-9)
    assert pa_mpjpe_mm(moved, target).max() < 1e-6


def test_procrustes_never_reflects():
    target = torch.randn(1, 1, 20, 3, dtype=torch.float64)
    mirrored = target * torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)  # a reflection, not a rotation
    assert pa_mpjpe_mm(mirrored, target).item() > 1.0


def test_pa_mpjpe_of_a_known_offset():
    target = torch.zeros(1, 2, 4, 3)
    target[..., 0, 0], target[..., 1, 0], target[..., 2, 1], target[..., 3, 1] = 1, -1, 1, -1
    pred = target.clone()
    pred[..., 0, 2] = 0.01  # one keypoint 10 mm off, out of the plane
    err = pa_mpjpe_mm(pred, target).item()
    assert 0 < err < 10.0 / 4 + 1e-6  # alignment can only reduce the mean of 10 mm / 4


def test_acceleration():
    t = torch.arange(30, dtype=torch.float64)
    linear = (t[None, :, None, None] * torch.tensor([0.01, 0.0, 0.0], dtype=torch.float64)).expand(1, 30, 45, 3)
    assert acceleration_mm(linear).item() == pytest.approx(0.0, abs=1e-9)
    quadratic = 0.5 * 0.002 * t[None, :, None, None] ** 2 * torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
    assert acceleration_mm(quadratic.expand(1, 30, 45, 3)).item() == pytest.approx(2.0, rel=1e-9)  # 2 mm / frame^2
    assert acceleration_error_mm(quadratic.expand(1, 30, 45, 3), linear).item() == pytest.approx(2.0, rel=1e-9)
    assert math.isfinite(acceleration_error_mm(linear, linear).item())


def test_heading_error_of_known_turns():
    from h4d.eval.metrics import heading_error_deg

    yaw = lambda deg: torch.tensor([0.0, math.radians(deg), 0.0])  # noqa: E731
    assert heading_error_deg(yaw(30), yaw(-20)).item() == pytest.approx(50.0, abs=1e-3)
    assert heading_error_deg(yaw(170), yaw(-170)).item() == pytest.approx(20.0, abs=1e-3)  # wraps
    # a pitch or roll alone does not change the heading
    pitch = torch.tensor([0.3, 0.0, 0.0])
    assert heading_error_deg(pitch, torch.zeros(3)).item() == pytest.approx(0.0, abs=1e-3)


def test_rotation_6d_is_a_rotation_and_identity_at_its_default():
    from h4d.body.rotations import rotation_6d_to_matrix

    m = rotation_6d_to_matrix(torch.randn(100, 6))
    assert torch.allclose(m @ m.transpose(-1, -2), torch.eye(3).expand(100, 3, 3), atol=1e-5)
    assert torch.allclose(torch.linalg.det(m), torch.ones(100), atol=1e-5)
    assert torch.allclose(rotation_6d_to_matrix(torch.tensor([1.0, 0, 0, 0, 1, 0])), torch.eye(3))


def test_iou_of_two_offset_cubes_is_the_known_fraction():
    import numpy as np
    import trimesh

    from h4d.eval.metrics import volumetric_iou

    a = trimesh.creation.box(extents=(1, 1, 1))
    b = trimesh.creation.box(extents=(1, 1, 1))
    b.apply_translation((0.5, 0, 0))  # overlap 0.5, union 1.5
    iou = volumetric_iou(np.asarray(b.vertices), b.faces, np.asarray(a.vertices), a.faces, n_points=100_000)
    assert iou == pytest.approx(1 / 3, abs=0.01)
    assert volumetric_iou(np.asarray(a.vertices), a.faces, np.asarray(a.vertices), a.faces) == pytest.approx(1.0)


def test_surface_scores_of_nested_spheres():
    import numpy as np
    import trimesh

    from h4d.eval.metrics import surface_scores

    sphere = trimesh.creation.icosphere(subdivisions=5)
    big = np.asarray(sphere.vertices) * 1.01  # 10 mm further out everywhere (radius 1 m)
    v = np.asarray(sphere.vertices)
    s = surface_scores(big, sphere.faces, v, sphere.faces, n_points=20_000)
    # two independent samplings of one surface are apart by the sampling spacing alone; the
    # 10 mm shift adds to it in quadrature (the neighbour is mostly radial + in-plane)
    same = surface_scores(v, sphere.faces, v, sphere.faces, n_points=20_000, with_iou=False)
    assert 5.0 < same["chamfer_l1_mm"] < 20.0  # ~ half the 25 mm spacing of 20k points on 12.6 m²
    for key in ("accuracy_mm", "completeness_mm"):
        assert s[key] == pytest.approx(np.hypot(10.0, same[key]), rel=0.1)
    assert s["chamfer_l2_cm2"] == pytest.approx(1.0 + same["chamfer_l2_cm2"], rel=0.15)  # (1 cm)^2 more
    assert s["iou"] == pytest.approx(1 / 1.01**3, abs=0.01)
