"""The cases the mutation run of h4d.eval.metrics (scripts/mutation.py metrics) showed no test
covered: input checks and their messages, a target away from the origin, small point sets,
per-window shapes, the units of the surface scores, the canonical-offset error."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.errors import InputError
from h4d.eval import metrics
from h4d.geometry.chamfer import chamfer_scores

PAIRED = [
    ("pve_mm", "PVE"),
    ("mpjpe_mm", "MPJPE"),
    ("pa_mpjpe_mm", "PA-MPJPE"),
    ("acceleration_error_per_frame_mm", "acceleration error"),
    ("acceleration_error_mm", "acceleration error"),
    ("offsets_l1_mm", "offset error"),
]


@pytest.mark.parametrize("name, label", PAIRED)
@pytest.mark.parametrize(
    "a, b",
    [
        ((2, 5, 24, 3), (2, 5, 24, 3 + 1)),
        ((5, 24, 3), (5, 24, 3)),
        ((2, 5, 24, 2), (2, 5, 24, 2)),
        ((2, 5, 24, 3), (1, 5, 24, 3)),
    ],
)
def test_every_paired_metric_names_itself_and_both_shapes(name, label, a, b):
    with pytest.raises(InputError) as info:
        getattr(metrics, name)(torch.zeros(a), torch.zeros(b))
    assert str(info.value) == f"{label}: prediction {a} and target {b} must be equal (B, T, K, 3)"


def test_heading_error_names_both_shapes():
    for a, b in (((4, 3), (5, 3)), ((4, 2), (4, 2))):
        with pytest.raises(InputError) as info:
            metrics.heading_error_deg(torch.zeros(a), torch.zeros(b))
        assert str(info.value) == f"heading error: root rotations {a} and {b} must be equal (..., 3)"


def test_procrustes_of_a_target_away_from_the_origin_and_a_small_set():
    """A target centred at (3, -2, 5) and point sets 2 cm across (squared spread below 1): the
    alignment undoes the similarity exactly, whatever the centroid and the size."""
    gen = torch.Generator().manual_seed(4)
    for spread in (1.0, 0.02):
        target = torch.randn(3, 24, 3, generator=gen, dtype=torch.float64) * spread + torch.tensor(
            [3.0, -2.0, 5.0], dtype=torch.float64
        )
        angle = torch.tensor(0.7, dtype=torch.float64)
        c, s = torch.cos(angle), torch.sin(angle)
        rotation = torch.tensor([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=torch.float64)
        predicted = 1.3 * (target - target.mean(-2, keepdim=True)) @ rotation + torch.tensor(
            [0.5, 0.1, -4.0], dtype=torch.float64
        )
        aligned = metrics.procrustes_align(predicted, target)
        assert (aligned - target).abs().max() < 1e-9 * max(1.0, spread), spread


def test_acceleration_is_per_window():
    """(B, T, K, 3) -> (B,): two windows with different accelerations keep their own values."""
    t = torch.arange(6, dtype=torch.float64)
    still = torch.zeros(6, 2, 3, dtype=torch.float64)
    falling = still.clone()
    falling[..., 1] = -0.5 * 0.002 * t[:, None] ** 2  # 2 mm / frame² downwards
    accel = metrics.acceleration_mm(torch.stack([still, falling]))
    assert accel.shape == (2,)
    torch.testing.assert_close(accel, torch.tensor([0.0, 2.0], dtype=torch.float64))


def test_offset_error_is_the_mean_vertex_l1_norm_in_mm():
    predicted = torch.zeros(2, 3, 4, 3, dtype=torch.float64)
    target = torch.zeros_like(predicted)
    target[0, :, :, 0] = 0.001  # 1 mm along x on every vertex of window 0
    target[1, 0, 0] = torch.tensor([0.003, -0.004, 0.012], dtype=torch.float64)  # one vertex of one frame: 19 mm L1
    error = metrics.offsets_l1_mm(predicted, target)
    torch.testing.assert_close(error, torch.tensor([1.0, 19.0 / 12.0], dtype=torch.float64))
    # non-zero predictions, against a loop over windows, frames and vertices
    gen = torch.Generator().manual_seed(1)
    predicted = (
        torch.randn(2, 4, 5, 3, generator=gen, dtype=torch.float64) * 0.01
    )  # 4 frames: not 3, as the coordinates
    target = torch.randn(2, 4, 5, 3, generator=gen, dtype=torch.float64) * 0.01
    expected = [
        np.mean([np.abs(predicted[b, f, v] - target[b, f, v]).sum().item() for f in range(4) for v in range(5)])
        * 1000.0
        for b in range(2)
    ]
    np.testing.assert_allclose(metrics.offsets_l1_mm(predicted, target).numpy(), expected, rtol=1e-12)


def test_surface_scores_are_the_chamfer_of_the_seeded_samples_in_mm_and_cm2():
    """The units and the seeds, exactly: surface points of the prediction with `seed`, of the
    truth with `seed + 1`, Chamfer in metres turned into mm and cm²."""
    import trimesh

    a = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    b = trimesh.creation.icosphere(subdivisions=2, radius=0.34)
    scores = metrics.surface_scores(a.vertices, a.faces, b.vertices, b.faces, n_points=2000, seed=5, with_iou=False)
    reference = chamfer_scores(
        metrics.surface_points(a.vertices, a.faces, 2000, 5), metrics.surface_points(b.vertices, b.faces, 2000, 6)
    )
    assert scores["chamfer_l1_mm"] == pytest.approx(reference["chamfer_l1"] * 1000.0, rel=1e-9)
    assert scores["chamfer_l2_cm2"] == pytest.approx(reference["chamfer_l2"] * 1e4, rel=1e-9)
    assert scores["accuracy_mm"] == pytest.approx(reference["accuracy"] * 1000.0, rel=1e-9)
    assert scores["completeness_mm"] == pytest.approx(reference["completeness"] * 1000.0, rel=1e-9)
    assert 30.0 < scores["accuracy_mm"] < 45.0  # the spheres are 40 mm apart, minus the facets' sag


def test_surface_points_are_seeded_and_on_the_surface():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    first = metrics.surface_points(sphere.vertices, sphere.faces, 500, seed=3)
    np.testing.assert_array_equal(first, metrics.surface_points(sphere.vertices, sphere.faces, 500, seed=3))
    assert not np.array_equal(first, metrics.surface_points(sphere.vertices, sphere.faces, 500, seed=4))
    assert first.dtype == np.float64 and np.abs(np.linalg.norm(first, axis=1) - 0.5).max() < 0.01


def test_iou_of_meshes_away_from_the_origin_and_of_open_meshes():
    import trimesh

    far = trimesh.creation.box(extents=(0.4, 0.4, 0.4))
    far.apply_translation([5.0, 7.0, -3.0])  # outside [0, 1]^3: the sample box must follow the meshes
    shifted = far.copy()
    shifted.apply_translation([0.2, 0.0, 0.0])  # half overlap: IoU 1/3
    iou = metrics.volumetric_iou(far.vertices, far.faces, shifted.vertices, shifted.faces, n_points=20000)
    assert iou == pytest.approx(1.0 / 3.0, abs=0.02)
    sheet = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]], [[0, 1, 2]])
    with pytest.raises(
        InputError, match=r"^IoU: neither mesh encloses any of the sampled points \(are the meshes closed\?\)$"
    ):
        metrics.volumetric_iou(sheet.vertices, sheet.faces, sheet.vertices, sheet.faces, n_points=500)
