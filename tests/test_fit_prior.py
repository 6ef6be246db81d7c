"""The Gaussian pose prior: fitted moments, penalty scale, round trip, the shipped one."""

import numpy as np
import pytest
import torch

from h4d.errors import InputError
from h4d.fit.prior import GaussianPosePrior


def test_prior_penalty_is_one_on_average_for_its_own_distribution(tmp_path):
    rng = np.random.default_rng(0)
    mix = rng.normal(size=(69, 69)) * 0.1
    poses = rng.normal(size=(20000, 69)) @ mix + 0.3
    prior = GaussianPosePrior.fit(np.concatenate([rng.normal(size=(20000, 3)), poses], 1))  # root ignored
    np.testing.assert_allclose(prior.mean, poses.mean(0), atol=1e-12)
    fresh = torch.as_tensor(rng.normal(size=(5000, 69)) @ mix + 0.3)
    assert prior.penalty(fresh).mean().item() == pytest.approx(1.0, abs=0.05)
    far = fresh + 1.0  # far off the distribution
    assert prior.penalty(far).mean().item() > 10
    prior.save(tmp_path / "p.npz")
    again = GaussianPosePrior.load(tmp_path / "p.npz")
    torch.testing.assert_close(again.penalty(fresh), prior.penalty(fresh))


def test_the_shipped_prior_prefers_training_like_poses():
    prior = GaussianPosePrior.packaged()
    assert prior.count > 1000
    mean = torch.as_tensor(np.concatenate([[0, 0, 0], prior.mean]))
    bent = mean.clone()
    bent[3 * 18 + 2] += 2.5  # an elbow bent 2.5 rad the wrong way
    assert prior.penalty(mean).item() < 1e-6 < prior.penalty(bent).item()


def test_bad_priors_are_refused(tmp_path):
    with pytest.raises(InputError):
        GaussianPosePrior.fit(np.zeros((10, 72)))  # too few poses
    with pytest.raises(InputError):
        GaussianPosePrior(np.zeros(5), np.eye(5), 1)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="bad.npz"):
        GaussianPosePrior.load(tmp_path / "bad.npz")
