"""Completion / prediction baselines on known rotations, and the per-frame body fit."""

import math

import numpy as np
import torch

from h4d.fit.baselines import extrapolate_poses, fit_per_frame, interpolate_poses
from h4d.fit.observations import Observations


def _turns(angles):
    poses = np.zeros((len(angles), 72), np.float32)
    poses[:, 1] = angles  # root about Y
    poses[:, 3 * 5] = np.asarray(angles) / 2  # a knee about X
    return poses


def test_slerp_fills_the_gap_at_constant_rate_and_holds_the_ends():
    poses = _turns([0.0, 0.0, 0.0, 0.0, 1.2, 0.0])
    observed = np.array([False, True, False, False, True, False])
    out = interpolate_poses(poses, observed)
    np.testing.assert_allclose(out[[2, 3], 1], [0.4, 0.8], atol=1e-6)  # thirds of the way from 0 to 1.2
    np.testing.assert_allclose(out[[2, 3], 15], [0.2, 0.4], atol=1e-6)
    np.testing.assert_allclose(out[0], poses[1], atol=1e-6)  # before the first observed: held
    np.testing.assert_allclose(out[5], poses[4], atol=1e-6)  # after the last
    np.testing.assert_array_equal(out[observed], poses[observed])


def test_constant_velocity_continues_a_steady_turn():
    rate = 0.1
    poses = _turns(rate * np.arange(20))
    out = extrapolate_poses(poses, 19, 30)
    np.testing.assert_allclose(out[20:, 1], rate * np.arange(20, 30), atol=1e-5)
    np.testing.assert_allclose(out[:20], poses, atol=1e-7)


def test_per_frame_fit_recovers_a_body_facing_away(toy_body):
    from h4d.geometry.sampling import sample_surface

    g = torch.Generator().manual_seed(0)
    betas = torch.zeros(2, 10)
    betas[:, 0] = 0.5
    poses = torch.zeros(2, 72)
    poses[:, 1] = math.pi * 0.9  # turned away from the +Z start
    poses[1, 3 * 16 + 2] = -0.8  # one frame lifts an arm
    with torch.no_grad():
        true = toy_body(betas, poses)
        points = sample_surface(true.vertices, toy_body.faces, 2048, g).numpy()
    fit = fit_per_frame(toy_body, Observations.full(points), iterations=150, points=1024)
    with torch.no_grad():
        out = toy_body(torch.as_tensor(fit.betas), torch.as_tensor(fit.poses))
    pve = (out.vertices - true.vertices).norm(dim=-1).mean(-1)
    assert (pve < 0.03).all(), pve  # within 3 cm on a ~1.7 m body (from a start 160 degrees off)
