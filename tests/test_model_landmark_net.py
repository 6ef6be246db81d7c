"""h4d.model.landmark_net: votes move with the input, and a few dozen steps on a tiny cache
clearly lower the landmark error."""

import numpy as np
import torch

from h4d.data.frame_cache import FrameCache, build_frame_cache
from h4d.model.landmark_net import LandmarkNet, LandmarkNetConfig, landmark_loss
from conftest import toy_pose_offsets


def test_landmarks_are_the_weighted_votes_and_follow_a_translation():
    torch.manual_seed(0)
    net = LandmarkNet(LandmarkNetConfig(point_widths=(16, 32), global_width=32, head_widths=(32, 16)), 7)
    for p in net.out.parameters():  # non-trivial votes and weights
        torch.nn.init.normal_(p, std=0.3)
    points = torch.randn(3, 50, 3) * 0.3
    out = net(points)
    votes = points[:, :, None] + out.offsets
    assert torch.allclose(out.weights.sum(1), torch.ones(3, 7), atol=1e-5)
    assert torch.allclose(out.landmarks, (out.weights[..., None] * votes).sum(1), atol=1e-5)
    spread = (out.weights * (votes - out.landmarks[:, None]).square().sum(-1)).sum(1).sqrt()
    assert torch.allclose(out.spread, spread, atol=1e-5)
    shift = torch.tensor([0.3, -1.2, 2.0])
    moved = net(points + shift)
    assert torch.allclose(moved.landmarks, out.landmarks + shift, atol=1e-5)
    # a permutation of the points changes nothing (max-pool and softmax over points)
    perm = torch.randperm(50)
    assert torch.allclose(net(points[:, perm]).landmarks, out.landmarks, atol=1e-5)


def test_a_few_dozen_steps_on_a_tiny_cache_lower_the_error(toy_dataset, toy_body, tmp_path):
    root, _, _ = toy_dataset
    cache_dir = tmp_path / "frames"
    build_frame_cache(
        root, cache_dir, frames=64, points=128, seed=1, progress=False, body=toy_body, pose_offsets_fn=toy_pose_offsets
    )
    cache = FrameCache(cache_dir)
    torch.manual_seed(0)
    net = LandmarkNet(
        LandmarkNetConfig(point_widths=(32, 64), global_width=64, head_widths=(64, 32)), cache.meta["landmarks"]
    )
    optimiser = torch.optim.Adam(net.parameters(), lr=3e-3)
    rng = np.random.default_rng(0)
    g = torch.Generator().manual_seed(0)
    fixed = cache.batch(np.arange(16), 128, torch.Generator().manual_seed(9))

    def error() -> float:
        with torch.no_grad():
            return float((net(fixed.points).landmarks - fixed.landmarks).norm(dim=-1).mean())

    before = error()
    for _ in range(60):
        batch = cache.batch(rng.integers(0, len(cache), 16), 128, g)
        loss, stats = landmark_loss(net(batch.points), batch.points, batch.landmarks, weight_loss=1.0)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    after = error()
    assert after < 0.6 * before, (before, after)
    assert set(stats) == {"landmark_mm", "vote_mm", "weight_ce"}


def test_the_mask_drops_landmarks_from_every_term():
    torch.manual_seed(0)
    net = LandmarkNet(LandmarkNetConfig(point_widths=(16, 32), global_width=32, head_widths=(32, 16)), 5)
    points = torch.randn(2, 40, 3) * 0.3
    target = torch.randn(2, 5, 3) * 0.3
    votes = net(points)
    full, stats = landmark_loss(votes, points, target, weight_loss=1.0)
    same, _ = landmark_loss(votes, points, target, weight_loss=1.0, mask=torch.ones(2, 5, dtype=torch.bool))
    assert torch.allclose(full, same)
    mask = torch.ones(2, 5, dtype=torch.bool)
    mask[:, 3] = False
    moved = target.clone()
    moved[:, 3] += 10.0  # a masked target may be anything
    masked, _ = landmark_loss(votes, points, moved, weight_loss=1.0, mask=mask)
    kept, _ = landmark_loss(net(points), points, target, weight_loss=1.0, mask=mask)
    assert torch.allclose(masked, kept, atol=1e-6)
    assert not torch.allclose(masked, full)
