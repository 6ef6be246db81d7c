"""Placing a decoded body by what its depth cameras see (h4d.apps.translation): the cost of
`seen_surface_centroids` per 30-frame window for 1, 2 and 4 cameras on the open-smpl mesh
(6890 vertices; hidden point removal per camera and frame), beside the whole surface's
`surface_centroids`, one thread, CPU time. Also how far the seen centroid of one camera sits
from the whole surface's, the offset the placement corrects.

    python benchmarks/bench_translation.py
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch

from bench_segment import walking_body  # the same body as the segmentation benchmark (run from benchmarks/)

from h4d.apps.translation import seen_surface_centroids, surface_centroids


def window(frames: int = 30) -> tuple[torch.Tensor, torch.Tensor]:
    """The segmentation benchmark's walking open-smpl body (bench_segment.walking_body), as tensors."""
    vertices, faces = walking_body(frames)
    return torch.from_numpy(vertices).float(), torch.from_numpy(faces)


def cameras(views: int, frames: int, floor: float) -> np.ndarray:
    """(T, C, 3) cameras 2.5 m from the body, 1.2 m above the floor, spread around it."""
    angles = 2 * np.pi * np.arange(views) / views
    ring = np.stack([2.5 * np.sin(angles), np.full(views, floor + 1.2), 2.5 * np.cos(angles)], 1)
    return np.broadcast_to(ring, (frames, views, 3)).copy()


def main(frames: int = 30, repeats: int = 3) -> None:
    torch.set_num_threads(1)
    vertices, faces = window(frames)
    t0 = time.process_time()
    for _ in range(repeats):
        whole = surface_centroids(vertices.double(), faces)
    rows = {"whole surface": {"s CPU / window": round((time.process_time() - t0) / repeats, 4)}}
    for views in (1, 2, 4):
        viewpoints = cameras(views, frames, float(vertices[..., 1].min()))
        t0 = time.process_time()
        for _ in range(repeats):
            seen = seen_surface_centroids(vertices, faces, viewpoints)
        seconds = (time.process_time() - t0) / repeats
        rows[f"{views} camera(s)"] = {
            "s CPU / window": round(seconds, 3),
            "ms CPU / frame": round(1000 * seconds / frames, 1),
            "mean offset from the whole surface's centroid (mm)": round(
                1000 * float((seen - whole).norm(dim=-1).mean()), 1
            ),
        }
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
