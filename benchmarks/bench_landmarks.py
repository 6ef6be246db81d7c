"""The per-frame landmark estimator's training rate against the compute limit of its FLOPs.

    python benchmarks/bench_landmarks.py --cache out/open4d-frames [--batch 32] [--reps 10] [--threads 1]
        [--point-widths 128,256 --global-width 512 --head-widths 512,256]   # another network size

Times one training step of `h4d landmarks train` (cache read + augmentation, forward, loss,
backward, Adam) and its parts, median over --reps steps after two warm-up steps, and the
frames per second that follow. The compute limit is the network's matmul FLOPs per frame
(forward 2 x MACs; backward twice that: the gradients of inputs and of weights) at the
float32 GEMM rate measured on the same threads here (a (B*N) x C x C' product of the
layers' own sizes): what the step would cost if it were nothing but its matrix products.
The ratio says how far the rest (softmax, the weighted vote means, the loss, memory
traffic) keeps it from that.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from h4d.data.frame_cache import FrameCache  # noqa: E402
from h4d.train.landmarks import LandmarkTrainConfig  # noqa: E402
from h4d.model.landmark_net import LandmarkNet, LandmarkNetConfig, landmark_loss  # noqa: E402


def gemm_gflops(rows: int, inner: int, cols: int, reps: int = 20) -> float:
    a, b = torch.randn(rows, inner), torch.randn(inner, cols)
    for _ in range(3):
        a @ b
    start = time.perf_counter()
    for _ in range(reps):
        a @ b
    return 2.0 * rows * inner * cols * reps / (time.perf_counter() - start) / 1e9


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cache", type=Path, required=True)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--reps", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--point-widths", default=None, help="e.g. 128,256 (default: the shipped 64,128)")
    parser.add_argument("--global-width", type=int, default=None)
    parser.add_argument("--head-widths", default=None, help="e.g. 512,256 (default: the shipped 256,128)")
    parser.add_argument("-o", "--output", type=Path, default=None, help="JSON results")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    config = LandmarkTrainConfig(batch_size=args.batch, lr=3e-3, weight_loss=1.0)
    widths = lambda text: tuple(int(w) for w in text.split(","))  # noqa: E731
    config.net = LandmarkNetConfig(
        point_widths=widths(args.point_widths) if args.point_widths else config.net.point_widths,
        global_width=args.global_width or config.net.global_width,
        head_widths=widths(args.head_widths) if args.head_widths else config.net.head_widths,
    )
    cache = FrameCache(args.cache)
    torch.manual_seed(0)
    net = LandmarkNet(config.net, cache.meta["landmarks"])
    optimiser = torch.optim.Adam(net.parameters(), lr=config.lr)
    rng, g = np.random.default_rng(0), torch.Generator().manual_seed(0)
    parts: dict[str, list[float]] = {"data": [], "forward": [], "loss": [], "backward": [], "optimiser": []}
    for rep in range(args.reps + 2):
        t0 = time.perf_counter()
        batch = cache.batch(rng.integers(0, len(cache), args.batch), config.n_points, g, config.augment)
        t1 = time.perf_counter()
        votes = net(batch.points)
        t2 = time.perf_counter()
        loss, _ = landmark_loss(
            votes, batch.points, batch.landmarks, config.dense_weight, weight_loss=config.weight_loss
        )
        t3 = time.perf_counter()
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        t4 = time.perf_counter()
        optimiser.step()
        t5 = time.perf_counter()
        if rep >= 2:
            for name, (a, b) in zip(parts, ((t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5))):
                parts[name].append(b - a)
    median = {name: statistics.median(values) for name, values in parts.items()}
    step = sum(median.values())
    rows = args.batch * config.n_points
    head = net.head_layers[0] if len(net.head_layers) else net.out  # a layer of the network's own size
    rate = gemm_gflops(rows, head.in_features, head.out_features)
    flops_per_frame = 3 * 2 * net.macs_per_point() * config.n_points  # forward + backward (2x)
    limit_s = flops_per_frame * args.batch / (rate * 1e9)
    result = {
        "machine": platform.processor() or platform.machine(),
        "threads": args.threads,
        "batch": args.batch,
        "points": config.n_points,
        "net": {
            "point_widths": config.net.point_widths,
            "global_width": config.net.global_width,
            "head_widths": config.net.head_widths,
        },
        "parameters": sum(p.numel() for p in net.parameters()),
        "macs_per_point": net.macs_per_point(),
        "step_s": step,
        "parts_s": median,
        "frames_per_s": args.batch / step,
        "gemm_gflops": rate,
        "compute_limit_step_s": limit_s,
        "limit_frames_per_s": args.batch / limit_s,
        "ratio_to_limit": step / limit_s,
    }
    print(json.dumps(result, indent=1))
    if args.output is not None:
        args.output.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
