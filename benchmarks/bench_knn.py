"""Nearest neighbours for Chamfer on this CPU: the KD-tree h4d uses (pykdtree, float32) against
scipy's cKDTree and the dense distance matrix it replaces, for the fitting size (8192 x 8192,
a near and a far cloud: a poor initial fit) and the evaluation size (100k x 100k).

    python benchmarks/bench_knn.py
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch
from scipy.spatial import cKDTree

from h4d.geometry.knn import nearest


def _time(fn, reps: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - start) / reps * 1000.0


def main() -> None:
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    body = rng.normal(size=(100_000, 3)).astype(np.float32) * [0.15, 0.5, 0.1]  # body-sized clouds
    near = body + rng.normal(scale=0.01, size=body.shape).astype(np.float32)
    turn = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], np.float32)
    far = body @ turn * 0.9 + [0.2, 0.0, 0.0]
    out = {}
    for n in (8192, 100_000):
        for label, query in (("near", near), ("far", far)):
            a, b = query[:n], body[:n]
            row = {
                "pykdtree build+query ms": _time(lambda: nearest(a, b), 5 if n > 10_000 else 30),
                "cKDTree build+query ms": _time(lambda: cKDTree(b).query(a, k=1), 5 if n > 10_000 else 30),
            }
            if n <= 8192:
                ta, tb = torch.from_numpy(a), torch.from_numpy(b)
                row["dense torch.cdist + min ms"] = _time(lambda: torch.cdist(ta, tb).min(1), 3)
            out[f"{n} x {n}, {label}"] = {k: round(v, 1) for k, v in row.items()}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
