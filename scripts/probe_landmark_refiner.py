"""Probe: does a second, local stage refine the landmark estimator's answers?

For every landmark of a frame, the `--k` points nearest to the first estimate (relative to it)
go through a small PointNet conditioned on the landmark (an embedding) and on the whole first
answer (all landmarks relative to the pelvis, one linear layer); like the first stage it
votes: per point an offset and a weight, the correction = the softmax-weighted mean of
(point - estimate + offset). The first stage is frozen; the refiner trains from the frame
cache for `--minutes` (Adam, constant then a cosine to 1 %), validated on the first
`--val-windows` windows of `val` (all 30 frames, 1024 points), once and applied twice.

    python scripts/probe_landmark_refiner.py runs/lm/best.pt --cache runs/cache0 --data out/open4d \
        --minutes 25 -o runs/refiner.json

What it measured (RESULTS.md, "What each part of the encoder buys"): 57.0 -> 55.5 mm on the
validation landmarks after 25 minutes, at 1.8x the first stage's cost per training step.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from h4d.data.frame_cache import FrameAugment, FrameCache
from h4d.io import write_json_atomic
from h4d.train.landmarks import joint_errors_mm, load_landmark_net, predict_landmarks, val_frames


class LocalRefiner(nn.Module):
    def __init__(self, num_landmarks: int, k: int = 64, width: int = 64, pooled: int = 128, context: int = 64):
        super().__init__()
        self.k = k
        self.embedding = nn.Embedding(num_landmarks, context)
        self.context = nn.Linear(num_landmarks * 3, context)
        self.first = nn.Linear(3, width)
        self.first_from_context = nn.Linear(context, width)
        self.second = nn.Linear(width, pooled)
        self.to_pooled = nn.Linear(pooled, pooled)
        self.head_from_points = nn.Linear(pooled, 128, bias=False)
        self.head_from_pooled = nn.Linear(pooled, 128)
        self.head_from_context = nn.Linear(context, 128, bias=False)
        self.head = nn.Linear(128, 64)
        self.out = nn.Linear(64, 4)
        with torch.no_grad():
            self.out.weight.mul_(0.1)
            self.out.bias.zero_()

    def forward(self, points: torch.Tensor, estimate: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """points (M, N, 3), estimate (M, L, 3) -> refined (M, L, 3), the local points
        relative to the estimate (M, L, k, 3) and their votes (M, L, k, 3)."""
        m = estimate.shape[0]
        k = min(self.k, points.shape[1])
        ids = torch.cdist(estimate, points).topk(k, dim=-1, largest=False).indices  # (M, L, k)
        local = points[torch.arange(m)[:, None, None], ids] - estimate[:, :, None]
        pose = (estimate - estimate[:, :1]).reshape(m, -1)
        context = F.relu(self.context(pose))[:, None] + self.embedding.weight[None]  # (M, L, C)
        x = F.relu(self.first(local) + self.first_from_context(context)[:, :, None])
        x = F.relu(self.second(x))
        pooled = F.relu(self.to_pooled(x)).max(dim=2, keepdim=True).values
        h = self.head_from_points(x) + self.head_from_pooled(pooled) + self.head_from_context(context)[:, :, None]
        h = F.relu(self.head(F.relu(h)))
        out = self.out(h)
        votes = local + out[..., :3]
        weights = torch.softmax(out[..., 3], dim=2)
        return estimate + (weights[..., None] * votes).sum(2), local, votes


def refiner_loss(refined, local, votes, estimate, target, sigma_m: float = 0.05) -> torch.Tensor:
    """The refined landmarks' mean error + the votes' error near the target (as the first stage's dense term)."""
    goal = (target - estimate)[:, :, None]
    with torch.no_grad():
        near = torch.softmax(-(local - goal).square().sum(-1) / (2 * sigma_m**2), dim=2)
    dense = (near * (votes - goal).norm(dim=-1)).sum(2).mean()
    return (refined - target).norm(dim=-1).mean() + dense


@torch.no_grad()
def refine(refiner: LocalRefiner, points: torch.Tensor, estimate: torch.Tensor, chunk: int = 64) -> torch.Tensor:
    return torch.cat([refiner(points[i : i + chunk], estimate[i : i + chunk])[0] for i in range(0, len(points), chunk)])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("estimator", type=Path, help="best.pt of `h4d landmarks train`")
    parser.add_argument("--cache", type=Path, required=True)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--minutes", type=float, default=25.0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--k", type=int, default=64)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--val-windows", type=int, default=25)
    parser.add_argument("-o", "--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    net, _ = load_landmark_net(args.estimator)
    net.requires_grad_(False)
    cache = FrameCache(args.cache)
    val_points, val_marks = val_frames(args.data, args.val_windows, 1024)
    val_first, _ = predict_landmarks(net, val_points)
    record = {"first_stage": joint_errors_mm(val_first, val_marks), "history": []}
    print("first stage:", record["first_stage"], flush=True)
    torch.manual_seed(0)
    refiner = LocalRefiner(cache.meta["landmarks"], k=args.k)
    optimiser = torch.optim.Adam(refiner.parameters(), lr=args.lr)
    generator, order = torch.Generator().manual_seed(1), np.random.default_rng(1)
    augment = FrameAugment(yaw=True, scale=0.05, noise_m=0.003)
    started, step, budget = time.monotonic(), 0, 60.0 * args.minutes
    while (elapsed := time.monotonic() - started) < budget:
        progress = elapsed / budget
        lr = args.lr if progress < 0.6 else args.lr * (0.01 + 0.495 * (1 + math.cos(math.pi * (progress - 0.6) / 0.4)))
        for group in optimiser.param_groups:
            group["lr"] = lr
        batch = cache.batch(order.integers(0, len(cache), 32), 1024, generator, augment)
        with torch.no_grad():
            first = net(batch.points).landmarks
        loss = refiner_loss(*refiner(batch.points, first), first, batch.landmarks)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        step += 1
        if step % 100 == 0:
            refiner.eval()
            once = refine(refiner, val_points, val_first)
            row = {
                "step": step,
                "seconds": time.monotonic() - started,
                "once": joint_errors_mm(once, val_marks),
                "twice": joint_errors_mm(refine(refiner, val_points, once), val_marks),
            }
            refiner.train()
            record["history"].append(row)
            print(row, flush=True)
    refiner.eval()
    once = refine(refiner, val_points, val_first)
    record["final"] = {
        "steps": step,
        "once": joint_errors_mm(once, val_marks),
        "twice": joint_errors_mm(refine(refiner, val_points, once), val_marks),
        "parameters": sum(p.numel() for p in refiner.parameters()),
    }
    print("final:", record["final"])
    if args.out:
        write_json_atomic(args.out, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
