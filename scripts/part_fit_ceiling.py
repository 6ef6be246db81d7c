"""How well the part-wise Kabsch read-out (`encoder.part_head`, h4d.model.part_rotations)
can recover the body when the per-point estimates are right, and how fast that degrades
as they get worse: the ceiling of the part-based encoder, and the accuracy its per-point
head must reach.

For the first windows of each split, points are drawn on the clothed mesh (the torch
reference sampler, seeded by the window) with their true parts and template positions;
the canonical positions get Gaussian noise of each sigma, and a fraction of the points
takes the part of a kinematic neighbour (parent or child: the errors a segmentation makes
at part boundaries). The fitted rotations and the true shape are skinned and scored like
`h4d eval` (PVE on the naked body, MPJPE / PA-MPJPE on the 45 keypoints).

    python scripts/part_fit_ceiling.py --data out/open4d --split val test --windows 40 \
        -o docs/results/part_fit_ceiling.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from h4d.body.joints import SMPL_PARENTS
from h4d.body.rotations import matrix_to_axis_angle
from h4d.data.correspondences import point_correspondences
from h4d.data.dataset import Open4DDataset
from h4d.eval.metrics import mpjpe_mm, pa_mpjpe_mm, pve_mm
from h4d.geometry.sampling import sample_surface_full
from h4d.io import write_json_atomic
from h4d.model.part_rotations import part_rotations

NEIGHBOURS = [
    [p for p in (SMPL_PARENTS[j],) if p >= 0] + [c for c, p in enumerate(SMPL_PARENTS) if p == j] for j in range(24)
]


def degrade(parts: torch.Tensor, canonical: torch.Tensor, sigma: float, flip: float, generator) -> tuple:
    """Noisy template positions and a fraction `flip` of the parts moved to a neighbour."""
    noisy = canonical + sigma * torch.randn(canonical.shape, generator=generator)
    flipped = parts.clone()
    chosen = torch.rand(parts.shape, generator=generator) < flip
    pick = torch.randint(0, 1 << 20, parts.shape, generator=generator)
    for j in range(24):
        mask = chosen & (parts == j)
        options = torch.tensor(NEIGHBOURS[j])
        flipped[mask] = options[pick[mask] % len(options)]
    return flipped, noisy


@torch.no_grad()
def score(dataset, windows: int, points: int, sigmas, flips) -> dict:
    body = dataset.body
    sums: dict[str, dict[str, float]] = {}
    count = min(windows, len(dataset)) if windows else len(dataset)
    for index in range(count):
        item = dataset[index]
        generator = torch.Generator().manual_seed(index)
        samples = sample_surface_full(item["vertices_clothed"], body.faces, points, generator)
        parts, canonical = point_correspondences(samples, body.faces, dataset.part_ids, body.v_template)
        frames = parts.shape[0]
        betas = item["betas"][None].expand(frames, -1)
        truth = body(betas=betas, pose=item["poses"])
        for sigma in sigmas:
            for flip in flips:
                labels, positions = degrade(parts, canonical, sigma, flip, generator)
                assigned = torch.nn.functional.one_hot(labels, 24).float()
                rotations = part_rotations(samples.points, positions, assigned, SMPL_PARENTS)
                out = body(betas=betas, pose=matrix_to_axis_angle(rotations).reshape(frames, 72))
                key = f"sigma={sigma:g} flip={flip:g}"
                row = sums.setdefault(key, {"pve_mm": 0.0, "mpjpe_mm": 0.0, "pa_mpjpe_mm": 0.0})
                row["pve_mm"] += float(pve_mm(out.vertices[None], truth.vertices[None]).mean()) / count
                row["mpjpe_mm"] += float(mpjpe_mm(out.keypoints[None], truth.keypoints[None]).mean()) / count
                row["pa_mpjpe_mm"] += float(pa_mpjpe_mm(out.keypoints[None], truth.keypoints[None]).mean()) / count
    return {"windows": count, "points_per_frame": points, "rows": sums}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--split", nargs="+", default=["val", "test"])
    parser.add_argument("--windows", type=int, default=40, help="first windows of each split (0 = all)")
    parser.add_argument("--points", type=int, default=1024, help="points per frame (the cpu config's)")
    parser.add_argument(
        "--sigmas",
        type=float,
        nargs="+",
        default=[0.0, 0.02, 0.05, 0.1],
        help="noise of the template positions, metres",
    )
    parser.add_argument(
        "--flips", type=float, nargs="+", default=[0.0, 0.1, 0.3], help="fractions of points given a neighbouring part"
    )
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    result = {}
    for split in args.split:
        dataset = Open4DDataset(args.data, split, n_points=args.points)
        result[split] = score(dataset, args.windows, args.points, args.sigmas, args.flips)
        print(split, json.dumps(result[split], indent=1))
    if args.output is not None:
        write_json_atomic(args.output, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
