"""Windows over sequences of any length and their cross-fade."""

import numpy as np
import pytest

from h4d.apps.sequences import blend, blend_weights, plan_windows, window_frames
from h4d.errors import InputError


@pytest.mark.parametrize("frames", [1, 29, 30, 31, 50, 95, 200])
def test_windows_cover_every_frame_and_weights_sum_to_one(frames):
    starts = plan_windows(frames, 30, 10)
    covered = np.zeros(frames, bool)
    for s in starts:
        covered[s : s + 30] = True
        assert s >= 0 and (frames <= 30 or s + 30 <= frames)
    assert covered.all()
    w = blend_weights(starts, frames)
    np.testing.assert_allclose(w.sum(0), 1.0)
    if frames > 1:
        assert np.abs(np.diff(w, axis=1)).max() < 0.5  # no jump from 0 to 1 between two frames


def test_cross_fade_is_linear_over_the_overlap():
    starts = plan_windows(50, 30, 10)
    assert starts == [0, 20]
    w = blend_weights(starts, 50)
    np.testing.assert_allclose(w[1, 20:30], np.arange(1, 11) / 11)
    a, b = np.zeros((30, 1)), np.ones((30, 1))
    out = blend([a, b], starts, 50)
    np.testing.assert_allclose(out[:20, 0], 0.0)
    np.testing.assert_allclose(out[30:, 0], 1.0)
    assert np.all(np.diff(out[:, 0]) >= 0) and np.diff(out[:, 0]).max() < 0.1  # a ramp, not a step


def test_short_sequences_are_padded_with_their_last_frame():
    frames, real = window_frames([np.zeros((3, 3)), np.ones((4, 3))], 0, 30)
    assert len(frames) == 30 and real.sum() == 2 and frames[-1].shape == (4, 3)
    with pytest.raises(InputError):
        plan_windows(0)
    with pytest.raises(InputError):
        plan_windows(40, 30, 30)
