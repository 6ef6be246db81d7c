"""GroupNorm on the graph decoder's vertex-major features (V, B, C), forward + backward:
h4d's `group_norm_vertex_major` (hand-written backward) against nn.GroupNorm on the
transposed tensor (what the layout would otherwise need), at the decoder's sizes
(open-smpl's 6890 vertices and its coarser levels, 30 frames, the shipped config's widths).

    python benchmarks/bench_group_norm.py [--reps 10]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
from torch import nn

from h4d.model.group_norm import group_norm_vertex_major


def _ms(fn, reps: int) -> float:
    fn()
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return round(statistics.median(times) * 1000.0, 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for vertices, channels, groups in ((6890, 64, 8), (6890, 16, 8), (3446, 96, 8), (1724, 160, 8)):
        norm = nn.GroupNorm(groups, channels)
        x = torch.randn(vertices, 30, channels, requires_grad=True)
        upstream = torch.randn(vertices, 30, channels)

        def ours():
            (group_norm_vertex_major(x, norm) * upstream).sum().backward()

        def torch_transposed():
            (norm(x.permute(1, 2, 0)).permute(2, 0, 1) * upstream).sum().backward()

        rows.append(
            {
                "shape (V, B, C)": [vertices, 30, channels],
                "groups": groups,
                "h4d vertex-major ms": _ms(ours, args.reps),
                "nn.GroupNorm transposed ms": _ms(torch_transposed, args.reps),
            }
        )
    print(
        "| (V, B, C) | h4d vertex-major, fwd+bwd ms | nn.GroupNorm on the transpose, fwd+bwd ms |\n| --- | --- | --- |"
    )
    for r in rows:
        print(f"| {tuple(r['shape (V, B, C)'])} | {r['h4d vertex-major ms']} | {r['nn.GroupNorm transposed ms']} |")
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
