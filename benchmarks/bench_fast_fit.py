"""The fast fit's settings: seconds per window and the error on the scored frames, for the
shipped fast variant and alternatives, on the first windows of reconstruction (all frames
observed), temporal completion (the stored masks) and future prediction (frames 0-19).

    python benchmarks/bench_fast_fit.py --data out/open4d [--windows 10] \
        [--variant '{"coarse_iterations": 40, "surface_points": 2048, "observed_points": 2048, "lr": 0.01}']

Each variant is a JSON object of FitConfig.fast() overrides ({} is the shipped setting). Run
as the benchmark runs a window: true translation, the encoder's codes as the start, 1024
input points. PVE / MPJPE / PA-MPJPE in mm over the scored frames (all, hidden or future ones).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from h4d.apps.reconstruct import reconstruct_window
from h4d.data.dataset import Open4DDataset
from h4d.eval.scoring import body_scores, mean_scores
from h4d.eval.tasks import observation_masks
from h4d.fit.autodecode import FitConfig
from h4d.model.checkpoint import load_trained_model
from h4d.paths import shipped_checkpoint

TASKS = ("reconstruction", "temporal_completion", "future_prediction")
PREVIOUS = {
    "coarse_iterations": 40,
    "surface_points": 2048,
    "observed_points": 2048,
    "lr": 0.01,
}  # the fast fit before eaf0bd7


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--checkpoint", default=str(shipped_checkpoint()))
    parser.add_argument("--split", default="test")
    parser.add_argument("--windows", type=int, default=10)
    parser.add_argument(
        "--variant", action="append", default=None, help="FitConfig.fast() overrides as JSON (repeatable)"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, _ = load_trained_model(args.checkpoint)
    model.eval()
    dataset = Open4DDataset(args.data, args.split, n_points=None, body=model.body)
    variants = [json.loads(v) for v in args.variant] if args.variant else [PREVIOUS, {}]
    rows = []
    for task in TASKS:
        masks = observation_masks(dataset, task)
        for changes in variants:
            config = FitConfig.fast(**changes)
            seconds, scores = [], []
            for index in range(min(args.windows, len(dataset))):
                item, observed = dataset[index], masks[index]
                scored = np.flatnonzero(~observed) if (~observed).any() else np.arange(30)
                start = time.perf_counter()
                result = reconstruct_window(
                    model,
                    list(item["points"].numpy()),
                    observed,
                    stage,
                    refine=config,
                    n_points=1024,
                    seed=index,
                    known_translation=np.zeros((30, 3)),
                )
                seconds.append(time.perf_counter() - start)
                scores.append(
                    body_scores(
                        result.vertices_naked, result.keypoints, item["vertices_naked"], item["keypoints"], scored
                    )
                )
            mean = mean_scores(scores)
            rows.append(
                {
                    "task": task,
                    "variant": changes,
                    "windows": len(seconds),
                    "median_s": round(float(np.median(seconds)), 2),
                    "max_s": round(float(np.max(seconds)), 2),
                    **{k: round(float(mean[k]), 1) for k in ("pve_mm", "mpjpe_mm", "pa_mpjpe_mm")},
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    print(
        "\n| task | variant | median s | max s | PVE | MPJPE | PA-MPJPE |\n| --- | --- | --- | --- | --- | --- | --- |"
    )
    for r in rows:
        print(
            f"| {r['task']} | `{json.dumps(r['variant']) if r['variant'] else 'shipped'}` | {r['median_s']} | {r['max_s']} "
            f"| {r['pve_mm']} | {r['mpjpe_mm']} | {r['pa_mpjpe_mm']} |"
        )


if __name__ == "__main__":
    main()
