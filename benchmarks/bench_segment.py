"""Finding the person in a depth recording (h4d.geometry.segment) at sensor size: a walking
open-smpl body in a rendered room (h4d.data.captures: 1, 2 or 4 Azure Kinect NFOV cameras,
640 x 576, noise, flying pixels), 10 frames; per frame the back-projection with the flying-pixel
filter (`capture_points`) and the segmentation (`segment_person`), one thread, CPU time (so
other jobs on the machine do not decide it). The issue's goal: <= 2 s per 4-camera frame.

    python benchmarks/bench_segment.py
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch

from h4d.body.model import BodyModel
from h4d.data.captures import CaptureConfig, capture_points, render_recording, segmentation_scores
from h4d.geometry.segment import segment_person


def walking_body(frames: int) -> tuple[np.ndarray, np.ndarray]:
    body = BodyModel.load("open-smpl")
    poses = torch.zeros(frames, 72)
    swing = 0.5 * torch.sin(torch.arange(frames) / 2.0)
    poses[:, 3], poses[:, 6] = swing, -swing  # the hips
    poses[:, 16 * 3 + 2], poses[:, 17 * 3 + 2] = -1.2, 1.2  # arms down
    with torch.no_grad():
        vertices = body(torch.zeros(frames, 10), poses).vertices.numpy()
    vertices = vertices - [0.0, vertices[..., 1].min(), 0.0]
    vertices = vertices + np.linspace(0, 0.8, frames)[:, None, None] * [1.0, 0.0, 0.0]
    return vertices, body.faces.numpy()


def main(frames: int = 10) -> None:
    torch.set_num_threads(1)
    world, faces = walking_body(frames)
    rows = {}
    for views in (1, 2, 4):
        capture = render_recording(world, faces, CaptureConfig(views=views), seed=0)
        t0 = time.process_time()
        points, pixels = capture_points(capture)
        t1 = time.process_time()
        result = segment_person(points)
        t2 = time.process_time()
        scores = segmentation_scores(capture, pixels, result.masks)
        rows[f"{views} camera(s)"] = {
            "points per frame": int(np.mean([len(p) for p in points])),
            "back-projection s CPU / frame": round((t1 - t0) / frames, 3),
            "segmentation s CPU / frame": round((t2 - t1) / frames, 3),
            "total s CPU / frame": round((t2 - t0) / frames, 3),
            "precision": round(scores["precision"], 4),
            "recall": round(scores["recall"], 4),
        }
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
