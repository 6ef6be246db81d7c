"""How well a part-based encoder's per-point head does on held-out windows: per-part
accuracy of the 24-way classifier and the canonical-position error, on points sampled
afresh (with their true parts and template positions) from the clothed meshes of the
first `--windows` windows of a split (stored evaluation points carry no labels).

    python scripts/part_head_accuracy.py runs/parts/stage0/best.pt --data out/open4d --split val \
        --windows 20 -o docs/results/part_head_val.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from h4d.body.joints import SMPL_JOINT_NAMES
from h4d.data.correspondences import point_correspondences
from h4d.data.dataset import Open4DDataset
from h4d.data.fast_sampling import sample_points_full
from h4d.errors import InputError
from h4d.io import write_json_atomic
from h4d.model.checkpoint import load_trained_model


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--split", default="val")
    parser.add_argument("--windows", type=int, default=20)
    parser.add_argument("--points", type=int, default=1024)
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, _, _ = load_trained_model(args.checkpoint)
    if model.encoder.temporal.part_head is None:
        raise InputError("the checkpoint's encoder has no per-point head (encoder.part_head)", args.checkpoint)
    body = model.body
    dataset = Open4DDataset(args.data, args.split, n_points=args.points, body=body)
    names = list(SMPL_JOINT_NAMES[: model.config.pose_dim // 3])  # the pose's joints (SMPL-H too)
    # mirror pairs by name, to tell left/right swaps from other confusions
    mirror = {
        i: names.index("right" + n[4:]) if n.startswith("left") else names.index("left" + n[5:])
        for i, n in enumerate(names)
        if n.startswith(("left", "right"))
    }
    hits, swapped, counts, canonical_error = (np.zeros(len(names)) for _ in range(4))
    generator = torch.Generator().manual_seed(0)
    for index in range(min(args.windows, len(dataset))):
        item = dataset[index]
        samples = sample_points_full(item["vertices_clothed"], body.faces, args.points, generator)
        parts, canonical = point_correspondences(samples, body.faces, dataset.part_ids, body.v_template)
        with torch.no_grad():
            estimates = model.encoder.temporal.point_estimates(samples.points[None])
        predicted = estimates.part_logits[0].argmax(-1).reshape(-1).numpy()
        truth = parts.reshape(-1).numpy()
        error = (estimates.canonical[0] - canonical).norm(dim=-1).reshape(-1).numpy()
        mirrored = np.array([mirror.get(int(t), -1) for t in truth])
        counts += np.bincount(truth, minlength=len(names))
        hits += np.bincount(truth[predicted == truth], minlength=len(names))
        swapped += np.bincount(truth[predicted == mirrored], minlength=len(names))
        canonical_error += np.bincount(truth, weights=error, minlength=len(names))
    total = counts.sum()
    per_part = {
        names[j]: {
            "points": int(counts[j]),
            "accuracy": float(hits[j] / counts[j]),
            "mirror_swaps": float(swapped[j] / counts[j]),
            "canonical_error_m": float(canonical_error[j] / counts[j]),
        }
        for j in range(len(names))
        if counts[j]
    }
    summary = {
        "accuracy": float(hits.sum() / total),
        "mirror_swaps": float(swapped.sum() / total),
        "canonical_error_m": float(canonical_error.sum() / total),
    }
    print(
        f"{args.checkpoint} on {args.split} ({min(args.windows, len(dataset))} windows): accuracy "
        f"{summary['accuracy']:.3f}, left/right swaps {summary['mirror_swaps']:.3f}, canonical error "
        f"{100 * summary['canonical_error_m']:.1f} cm"
    )
    for name, row in per_part.items():
        print(
            f"  {name:16s} acc {row['accuracy']:.2f}  swaps {row['mirror_swaps']:.2f}  "
            f"canonical {100 * row['canonical_error_m']:.1f} cm"
        )
    if args.output is not None:
        write_json_atomic(
            args.output,
            {
                "checkpoint": str(args.checkpoint),
                "split": args.split,
                "windows": min(args.windows, len(dataset)),
                "points": args.points,
                **summary,
                "per_part": per_part,
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
