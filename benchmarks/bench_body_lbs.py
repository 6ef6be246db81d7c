"""LBS speed: one 30-frame window of the body, forward and forward+backward.

python benchmarks/bench_body_lbs.py [--threads 1] [--repeats 20]
"""

from __future__ import annotations

import argparse
import time

import torch

from h4d.body.model import BodyModel


def median_seconds(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--frames", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"| body | vertices | frames | forward ms | forward+backward ms |  (threads={args.threads})")
    print("| --- | --- | --- | --- | --- |")
    for name in ("open-smpl", "open-smpl-lite"):
        body = BodyModel.load(name)
        g = torch.Generator().manual_seed(0)
        pose = (torch.randn(args.frames, 72, generator=g) * 0.3).requires_grad_()
        betas = torch.randn(1, 10, generator=g).requires_grad_()
        offsets = torch.zeros(args.frames, body.num_vertices, 3, requires_grad=True)

        def forward():
            with torch.no_grad():
                body(betas, pose, offsets=offsets)

        def forward_backward():
            body(betas, pose, offsets=offsets).vertices.square().sum().backward()

        f = median_seconds(forward, args.repeats) * 1000
        fb = median_seconds(forward_backward, args.repeats) * 1000
        print(f"| {name} | {body.num_vertices} | {args.frames} | {f:.1f} | {fb:.1f} |")


if __name__ == "__main__":
    main()
