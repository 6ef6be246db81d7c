"""How well hidden point removal (`h4d.geometry.visibility`) matches ray casting on clothed
bodies, per exponent: the exponent of `visible_points` is chosen from this table.

    python scripts/calibrate_visibility.py --data out/open4d --frames 40 -o visibility.json

Frames of random training windows, their clothed surface sampled as the frame cache samples
it (2048 points), seen from a camera 1.5-4 m away at a random heading and -10..30 degrees of
elevation. The truth: a point is seen when the ray from the camera to it meets the surface no
nearer than 1 cm before it (Embree through trimesh). Scores: precision and recall of the
"seen" points, and the fraction of points seen.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from h4d.data.dataset import Open4DDataset
from h4d.data.fast_sampling import sample_points_full
from h4d.geometry.visibility import visible_points
from h4d.io import write_json_atomic


def ray_cast_seen(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, camera: np.ndarray) -> np.ndarray:
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    directions = points - camera
    distance = np.linalg.norm(directions, axis=1)
    hits, rays, _ = RayMeshIntersector(mesh).intersects_location(
        np.broadcast_to(camera, points.shape), directions / distance[:, None], multiple_hits=False
    )
    first = np.full(len(points), np.inf)
    first[rays] = np.linalg.norm(hits - camera, axis=1)
    return first >= distance - 0.01


def random_camera(centre: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    heading, elevation = rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(-10, 30))
    direction = np.array([np.cos(elevation) * np.sin(heading), np.sin(elevation), np.cos(elevation) * np.cos(heading)])
    return centre + rng.uniform(1.5, 4.0) * direction


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--exponents", default="1,1.5,2,2.5,3,4")
    parser.add_argument("-o", "--out", default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    dataset = Open4DDataset(args.data, "train", n_points=16, seed=0, frames_per_window=1)
    faces = dataset.body.faces.numpy()
    exponents = [float(e) for e in args.exponents.split(",")]
    rows = {e: [] for e in exponents}
    for k in range(args.frames):
        item = dataset[int(rng.integers(len(dataset)))]
        vertices = item["vertices_clothed"][0].double().numpy()
        g = torch.Generator().manual_seed(k)
        points = (
            sample_points_full(item["vertices_clothed"][:1], dataset.body.faces, 2048, g).points[0].double().numpy()
        )
        camera = random_camera(points.mean(0), rng)
        truth = ray_cast_seen(vertices, faces, points, camera)
        for e in exponents:
            seen = visible_points(points, camera, e)
            both = (seen & truth).sum()
            rows[e].append((both / max(seen.sum(), 1), both / max(truth.sum(), 1), seen.mean(), truth.mean()))
    table = {
        str(e): dict(
            zip(("precision", "recall", "seen_fraction", "true_seen_fraction"), np.mean(r, 0).round(4).tolist())
        )
        for e, r in rows.items()
    }
    for e, scores in table.items():
        print(f"exponent {e:>4s}  " + "  ".join(f"{k} {v:.3f}" for k, v in scores.items()))
    if args.out:
        write_json_atomic(args.out, {"frames": args.frames, "by_exponent": table})
    return 0


if __name__ == "__main__":
    sys.exit(main())
