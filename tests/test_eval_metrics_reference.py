"""Every metric against an independent computation on non-degenerate, seeded inputs.

The answers here come from somewhere other than h4d.eval.metrics: plain numpy loops, a
brute-force search over similarity transforms, closed forms (a sphere lens's volume,
constant acceleration), all-pairs distances. Tolerances are fractions of a millimetre, so
a metric that forgets the target's pelvis, ignores the reflection fix in the Procrustes
scale, averages over the wrong axis or squares the wrong term fails here.
"""

import math

import numpy as np
import pytest
import torch
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from h4d.eval.metrics import (
    acceleration_error_mm,
    acceleration_error_per_frame_mm,
    acceleration_mm,
    heading_error_deg,
    mpjpe_mm,
    pa_mpjpe_mm,
    procrustes_align,
    pve_mm,
    volumetric_iou,
)
from h4d.geometry.chamfer import chamfer_scores


def _pair(seed: int, batch: int = 3, frames: int = 4, points: int = 45):
    """A prediction and a target (metres), the target far from the origin with a moving pelvis."""
    rng = np.random.default_rng(seed)
    target = rng.normal(0, 0.3, (batch, frames, points, 3)) + rng.normal(0, 2.0, (batch, 1, 1, 3))
    predicted = target + rng.normal(0, 0.05, target.shape) + rng.normal(0, 0.5, (batch, frames, 1, 3))
    return predicted, target


def test_pve_and_mpjpe_equal_plain_loops():
    predicted, target = _pair(0)
    b, t, k, _ = target.shape
    pve, mpjpe = np.zeros(b), np.zeros(b)
    for i in range(b):
        for f in range(t):
            for j in range(k):
                pve[i] += np.linalg.norm(predicted[i, f, j] - target[i, f, j])
                mpjpe[i] += np.linalg.norm(
                    (predicted[i, f, j] - predicted[i, f, 0]) - (target[i, f, j] - target[i, f, 0])
                )
    pve, mpjpe = pve / (t * k) * 1000, mpjpe / (t * k) * 1000
    p, q = torch.from_numpy(predicted), torch.from_numpy(target)
    assert np.allclose(pve_mm(p, q).numpy(), pve, atol=1e-6)
    assert np.allclose(mpjpe_mm(p, q).numpy(), mpjpe, atol=1e-6)
    # the two differ: a translation per frame (0.5 m here) counts in PVE only
    assert (pve - mpjpe).min() > 100


def _brute_force_pa_error(points: np.ndarray, target: np.ndarray, restarts: int = 6) -> float:
    """min over rotation R (proper), scale s > 0, translation c of mean |s R p + c - q|, by
    numerical minimisation of the squared error from several starts; returns the mean
    distance at the least-squares optimum, in the points' unit."""
    rng = np.random.default_rng(0)

    def residual(x):
        rot = Rotation.from_rotvec(x[:3]).as_matrix()
        moved = np.exp(x[3]) * points @ rot.T + x[4:]
        return moved

    def cost(x):
        return np.square(residual(x) - target).sum()

    best = None
    for _ in range(restarts):
        x0 = np.concatenate([rng.normal(0, 1.5, 3), [0.0], target.mean(0) - points.mean(0)])
        result = minimize(cost, x0, method="BFGS", options={"gtol": 1e-12, "maxiter": 5000})
        if best is None or result.fun < best.fun:
            best = result
    return float(np.linalg.norm(residual(best.x) - target, axis=-1).mean())


@pytest.mark.parametrize("case", ["noisy", "reflected", "scaled"])
def test_pa_mpjpe_equals_a_brute_force_similarity_fit(case):
    rng = np.random.default_rng({"noisy": 1, "reflected": 2, "scaled": 3}[case])
    target = rng.normal(0, 0.3, (24, 3)) * np.array([0.4, 1.0, 0.2])  # a body-like, non-planar spread
    if case == "noisy":
        rot = Rotation.from_rotvec(rng.normal(0, 1, 3)).as_matrix()
        predicted = 0.9 * (target + rng.normal(0, 0.03, target.shape)) @ rot.T + 1.5
    elif case == "reflected":  # the best orthogonal map is a mirror: the fix must keep a rotation
        predicted = target * np.array([-1.0, 1.0, 1.0]) + rng.normal(0, 0.01, target.shape)
    else:  # an exact similarity: the answer is 0
        rot = Rotation.from_rotvec(rng.normal(0, 1, 3)).as_matrix()
        predicted = 1.8 * target @ rot.T + np.array([0.3, -2.0, 1.0])
    expected = _brute_force_pa_error(predicted, target) * 1000
    got = pa_mpjpe_mm(torch.from_numpy(predicted)[None, None], torch.from_numpy(target)[None, None]).item()
    assert got == pytest.approx(expected, abs=1e-3), (case, got, expected)
    if case == "scaled":
        assert got < 1e-6
    if case == "reflected":
        assert got > 50  # a mirror image cannot be rotated onto the original
        aligned = procrustes_align(torch.from_numpy(predicted), torch.from_numpy(target)).numpy()
        # the aligned prediction is a proper similarity image: same orientation (no mirror)
        a, b = predicted - predicted.mean(0), aligned - aligned.mean(0)
        map_, *_ = np.linalg.lstsq(a, b, rcond=None)
        assert np.linalg.det(map_) > 0


def test_pa_mpjpe_averages_frames_and_keypoints_per_window():
    predicted, target = _pair(4, batch=2, frames=3, points=10)
    expected = np.zeros(2)
    for b in range(2):
        expected[b] = (
            np.mean([_brute_force_pa_error(predicted[b, f], target[b, f], restarts=3) for f in range(3)]) * 1000
        )
    got = pa_mpjpe_mm(torch.from_numpy(predicted), torch.from_numpy(target)).numpy()
    assert np.allclose(got, expected, atol=1e-3)


def test_acceleration_metrics_equal_closed_forms_and_loops():
    t = np.arange(30, dtype=np.float64)
    # constant acceleration a = 3 mm / frame^2 along a fixed direction, for every keypoint
    direction = np.array([0.6, 0.0, 0.8])
    motion = 0.5 * 0.003 * t[:, None, None] ** 2 * direction + np.random.default_rng(5).normal(0, 1, (1, 45, 3))
    motion = torch.from_numpy(motion)[None]
    assert acceleration_mm(motion).item() == pytest.approx(3.0, abs=1e-9)
    still = motion[:, :1].expand_as(motion)
    assert acceleration_error_mm(motion, still).item() == pytest.approx(3.0, abs=1e-9)
    predicted, target = _pair(6, batch=2, frames=7, points=5)
    expected = np.zeros((2, 5))
    for b in range(2):
        for f in range(1, 6):
            d = [predicted[b, g] - target[b, g] for g in (f - 1, f, f + 1)]
            expected[b, f - 1] = np.linalg.norm(d[2] - 2 * d[1] + d[0], axis=-1).mean() * 1000
    p, q = torch.from_numpy(predicted), torch.from_numpy(target)
    assert np.allclose(acceleration_error_per_frame_mm(p, q).numpy(), expected, atol=1e-6)
    assert np.allclose(acceleration_error_mm(p, q).numpy(), expected.mean(1), atol=1e-6)


def test_heading_error_equals_scipy_yaw_of_random_rotations():
    rng = np.random.default_rng(7)
    a, b = rng.normal(0, 1.2, (50, 3)), rng.normal(0, 1.2, (50, 3))
    forward_a = Rotation.from_rotvec(a).apply([0.0, 0.0, 1.0])
    forward_b = Rotation.from_rotvec(b).apply([0.0, 0.0, 1.0])
    yaw = lambda f: np.degrees(np.arctan2(f[:, 0], f[:, 2]))  # noqa: E731  (Y up, facing +Z)
    expected = np.abs((yaw(forward_a) - yaw(forward_b) + 180) % 360 - 180)
    got = heading_error_deg(torch.from_numpy(a), torch.from_numpy(b)).numpy()
    assert np.allclose(got, expected, atol=1e-6)
    assert expected.max() > 90  # the set covers large errors, not only small ones


def _sphere(radius: float, centre=(0.0, 0.0, 0.0)):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    return np.asarray(mesh.vertices) + np.asarray(centre), np.asarray(mesh.faces)


def test_iou_of_overlapping_spheres_equals_the_lens_volume():
    r1, r2, d = 0.5, 0.4, 0.45
    lens = (
        math.pi
        * (r1 + r2 - d) ** 2
        * (d * d + 2 * d * r2 - 3 * r2 * r2 + 2 * d * r1 + 6 * r1 * r2 - 3 * r1 * r1)
        / (12 * d)
    )
    union = 4 / 3 * math.pi * (r1**3 + r2**3) - lens
    a, fa = _sphere(r1)
    b, fb = _sphere(r2, (d, 0.0, 0.0))
    # 200k samples: binomial sd of the estimate ~0.002; the icosphere is inside its sphere by < 0.1 %
    assert volumetric_iou(a, fa, b, fb, n_points=200_000) == pytest.approx(lens / union, abs=0.008)


def test_chamfer_scores_equal_all_pairs_distances():
    rng = np.random.default_rng(8)
    predicted = rng.normal(0, 1, (300, 3))
    target = rng.normal(0.2, 0.8, (200, 3))
    distances = np.linalg.norm(predicted[:, None] - target[None], axis=-1)
    accuracy, completeness = distances.min(1), distances.min(0)
    scores = chamfer_scores(predicted, target)
    assert scores["accuracy"] == pytest.approx(accuracy.mean(), rel=1e-6)
    assert scores["completeness"] == pytest.approx(completeness.mean(), rel=1e-6)
    assert scores["chamfer_l1"] == pytest.approx((accuracy.mean() + completeness.mean()) / 2, rel=1e-6)
    assert scores["chamfer_l2"] == pytest.approx(
        (np.square(accuracy).mean() + np.square(completeness).mean()) / 2, rel=1e-6
    )
