"""Axis-angle continuity: the LMM adds poses in axis-angle space, so clips and windows
must not jump between representatives of the same rotation."""

import numpy as np
import torch

from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from h4d.body.rotations import canonical_window, unwrap_axis_angle


def spinning(turns: float = 3.0, frames: int = 90) -> tuple[np.ndarray, torch.Tensor]:
    t = np.linspace(0, 2 * np.pi * turns, frames)
    axis = np.array([0.1, 1.0, 0.2]) / np.linalg.norm([0.1, 1.0, 0.2])
    rotations = axis_angle_to_matrix(torch.tensor(t[:, None] * axis))
    return matrix_to_axis_angle(rotations).numpy(), rotations


def test_unwrap_removes_jumps_through_pi_and_identity():
    raw, rotations = spinning()  # passes through pi and exactly through identity (2 pi)
    assert np.abs(np.diff(raw, axis=0)).max() > 3.0
    unwrapped = unwrap_axis_angle(raw)
    assert np.abs(np.diff(unwrapped, axis=0)).max() < 0.25  # one frame's true step is 0.21 rad
    assert (axis_angle_to_matrix(torch.tensor(unwrapped)) - rotations).abs().max() < 1e-9


def test_canonical_window_keeps_rotations_and_starts_canonical():
    raw, _ = spinning()
    clip = np.tile(unwrap_axis_angle(raw)[:, None, :], (1, 24, 1)).reshape(-1, 72)
    windows = np.stack([clip[s : s + 30] for s in (0, 25, 50)])  # later windows start past 2 pi
    out = canonical_window(windows)
    first = np.linalg.norm(out[:, 0].reshape(3, 24, 3), axis=-1)
    assert (first <= np.pi + 1e-6).all()
    assert np.abs(np.diff(out, axis=1)).max() < 0.25
    same = axis_angle_to_matrix(torch.tensor(out.reshape(-1, 3))) - axis_angle_to_matrix(
        torch.tensor(windows.reshape(-1, 3))
    )
    assert same.abs().max() < 1e-9
