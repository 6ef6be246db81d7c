"""Surface sampling (h4d.geometry.sampling.sample_surface) at the dataset's size: 30 unrelated
frames of a 7k-vertex, 14k-face mesh (open-smpl's size, the general fallback path), 8192
points per frame, one thread, CPU time (so other jobs on the machine do not decide it).

    python benchmarks/bench_sampling.py
"""

from __future__ import annotations

import json
import time

import torch

from h4d.geometry.sampling import sample_surface


def main(reps: int = 10) -> None:
    torch.set_num_threads(1)
    g = torch.Generator().manual_seed(0)
    verts = torch.rand(30, 7000, 3, generator=g)
    faces = torch.randint(0, 7000, (14000, 3), generator=g)
    rows = {}
    for points in (2048, 8192):
        sample_surface(verts, faces, points, g)  # warm-up
        t0 = time.process_time()
        for _ in range(reps):
            sample_surface(verts, faces, points, g)
        per_call = (time.process_time() - t0) / reps
        rows[f"{points} points"] = {
            "ms CPU per 30-frame call": round(per_call * 1000, 1),
            "points/s": round(30 * points / per_call),
        }
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
