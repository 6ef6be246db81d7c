from __future__ import annotations

import numpy as np
import pytest

from h4d.motion.resample import resample, sample_times
from h4d.body.rotations import axis_rotation, rotation_angle


def test_sample_times():
    np.testing.assert_allclose(sample_times(121, 120.0, 30.0), np.arange(31) * 4.0)
    assert len(sample_times(5, 25.0, 30.0)) == 5  # 0.16 s -> frames at 0, 1/30, ..., 4/30


def test_slerp_constant_speed_and_linear_translation():
    # A yaw turning at 1 rad per source frame, sampled 2.5x denser: angle grows linearly.
    t = 6
    angles = np.arange(t) * 1.0
    rot = axis_rotation("y", angles)[:, None]  # (T, 1, 3, 3)
    trans = np.stack([np.arange(t) * 0.1, np.zeros(t), np.zeros(t)], 1)
    r2, tr2 = resample(rot, trans, 10.0, 25.0)
    positions = sample_times(t, 10.0, 25.0)
    expected = axis_rotation("y", positions)
    err = rotation_angle(np.swapaxes(r2[:, 0], -1, -2) @ expected)
    assert err.max() < 1e-6
    np.testing.assert_allclose(tr2[:, 0], positions * 0.1, atol=1e-12)


def test_slerp_takes_short_way():
    rot = axis_rotation("x", np.array([0.0, np.radians(170), np.radians(-170)]))[:, None]
    r2, _ = resample(rot, np.zeros((3, 3)), 1.0, 2.0)
    # Between +170 and -170 degrees the short way passes 180, not 0.
    assert rotation_angle(r2[3, 0]) == pytest.approx(180.0, abs=1e-6)
