"""The fast auto-decoding protocol with its priors scaled down: PVE of the fitted naked body
against the feed-forward encoder, per prior scale (RESULTS.md "The benchmark": the fast fit's
constant weights are the reference schedule's first-iteration weights, where the priors
dominate), on one task of PROTOCOL.md with encoder initialisation:
- novel: all frames observed, every frame scored (the `novel` split);
- completion: the stored 15-of-30 observation masks, the 15 hidden frames scored;
- prediction: frames 0-19 observed, 20-29 scored.
`--windows` are positions within the task's range of the split.

    python scripts/compare_fit_priors.py src/h4d/model/assets/h4d-cpu.pt --data out/open4d --windows 0 3 6 9 \
        --scales 1 0.01 0.001 0 -o docs/results/fit_priors_novel.json
    python scripts/compare_fit_priors.py src/h4d/model/assets/h4d-cpu.pt --data out/open4d --task completion \
        --split test --windows 0 3 6 9 --scales 1 0.01 0.001 0 -o docs/results/fit_priors_completion.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from h4d.apps.reconstruct import reconstruct_window
from h4d.data.dataset import Open4DDataset
from h4d.eval.scoring import body_scores
from h4d.eval.tasks import TaskOptions, dataset_tasks, fit_window, observation_masks
from h4d.fit.autodecode import FitConfig
from h4d.io import write_json_atomic
from h4d.model.checkpoint import load_trained_model


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--task", choices=["novel", "completion", "prediction"], default="novel")
    parser.add_argument("--split", default="novel")
    parser.add_argument("--windows", type=int, nargs="+", default=[0, 3, 6, 9])
    parser.add_argument(
        "--scales",
        type=float,
        nargs="+",
        default=[1.0, 0.01, 0.001, 0.0],
        help="factors on the reference's first-iteration shape (1.0) and pose (0.1) prior weights "
        "(the fast protocol's default: x0.001)",
    )
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, _ = load_trained_model(args.checkpoint)
    dataset = Open4DDataset(args.data, args.split, n_points=1024, body=model.body)
    base = FitConfig()  # the reference's weights, which the fast protocol scales
    task = {"novel": "novel_motions", "completion": "temporal_completion", "prediction": "future_prediction"}[args.task]
    first, last = dataset_tasks(dataset).get(task, [0, len(dataset)])
    masks = observation_masks(dataset, task)
    rows: dict[str, list[float]] = {"feed-forward": []} | {f"priors x{s:g}": [] for s in args.scales}
    for position in args.windows:
        index = first + position
        if index >= last:
            parser.error(f"window {position} is outside the {last - first} windows of {args.task} on {args.split}")
        item, observed = dataset[index], masks[index]
        scored = np.flatnonzero(~observed) if args.task != "novel" else None
        truth = (item["vertices_naked"], item["keypoints"], scored)
        points = item["points"].numpy().astype(np.float64)
        ff = reconstruct_window(
            model,
            list(points),
            observed,
            stage,
            n_points=1024,
            seed=index,
            known_translation=np.zeros((len(observed), 3)),
        )
        rows["feed-forward"].append(body_scores(ff.vertices_naked, ff.keypoints, *truth)["pve_mm"])
        for scale in args.scales:
            config = FitConfig.fast(
                shape_prior_weight=base.shape_prior_weight * scale, pose_prior_weight=base.pose_prior_weight * scale
            )
            result, _ = fit_window(
                model, stage, item, observed, TaskOptions(fit=config, init="encoder", progress=False), index
            )
            rows[f"priors x{scale:g}"].append(body_scores(result.vertices_naked, result.keypoints, *truth)["pve_mm"])
        print(index, {k: round(v[-1], 1) for k, v in rows.items()}, flush=True)
    summary = {k: float(np.mean(v)) for k, v in rows.items()}
    print("mean PVE (mm):", {k: round(v, 1) for k, v in summary.items()})
    if args.output is not None:
        write_json_atomic(
            args.output,
            {
                "checkpoint": str(args.checkpoint),
                "task": args.task,
                "split": args.split,
                "windows": [first + w for w in args.windows],
                "pve_mm": rows,
                "mean_pve_mm": summary,
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
