"""Where an auto-decoding iteration spends its time (torch profiler), and seconds per
iteration for the reference protocol and the fast variant, on one window of a built
dataset with the shipped model, and the reference's floor: its data term with no network.

    python benchmarks/bench_fitting.py --data out/open4d [--iterations 5]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from h4d.data.dataset import Open4DDataset
from h4d.fit.autodecode import FitConfig, _objective, random_codes
from h4d.fit.observations import Observations
from h4d.fit.prior import GaussianPosePrior
from h4d.geometry.chamfer import chamfer_loss
from h4d.geometry.knn import KDTrees
from h4d.geometry.sampling import sample_surface
from h4d.model.checkpoint import load_trained_model
from h4d.model.h4d import Codes
from h4d.paths import shipped_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--checkpoint", default=str(shipped_checkpoint()))
    parser.add_argument("--iterations", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, _ = load_trained_model(args.checkpoint)
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    item = Open4DDataset(args.data, "test", n_points=None, body=model.body)[0]
    prior = GaussianPosePrior.packaged()
    out = {}
    for name, config, fit_stage in (
        ("reference (stage 2, all 30 frames, 8192 points)", FitConfig(), 2),
        ("fast: coarse pass (stage 1, 1024 points)", FitConfig.fast(), 1),
        ("fast: full pass (stage 2, 4 frames, 1024 points)", FitConfig.fast(), 2),
    ):
        obs = Observations.full(item["points"].numpy()).subsampled(config.observed_points)
        trees = KDTrees(obs.frames)
        tree_of = {t: t for t in range(30)}
        g = torch.Generator().manual_seed(0)
        codes = Codes(*(t.requires_grad_(True) for t in random_codes(model, 1, 0.01, g).tensors()))
        translation = torch.zeros(30, 3)
        times = []
        for it in range(args.iterations + 1):
            start = time.perf_counter()
            terms = _objective(model, codes, translation, obs, trees, tree_of, fit_stage, config, prior, g, it)
            terms["total"].backward()
            times.append(time.perf_counter() - start)
        out[name] = {"seconds_per_iteration": round(float(np.median(times[1:])), 3)}
        with torch.profiler.profile() as prof:
            terms = _objective(model, codes, translation, obs, trees, tree_of, fit_stage, config, prior, g, 0)
            terms["total"].backward()
        table = prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=8)
        print(f"== {name}: {out[name]['seconds_per_iteration']} s / iteration\n{table}")
    # The reference's floor: its data term alone (sampling 8192 points on 30 meshes, Chamfer
    # both ways, backward) on the true clothed surfaces, with no network at all.
    obs = Observations.full(item["points"].numpy())
    trees = KDTrees(obs.frames)
    g = torch.Generator().manual_seed(0)
    times = []
    for _ in range(args.iterations + 1):
        vertices = item["vertices_clothed"].float().clone().requires_grad_(True)
        start = time.perf_counter()
        samples = sample_surface(vertices, model.body.faces, FitConfig().surface_points, g)
        chamfer_loss(samples, trees, list(range(30))).mean().backward()
        times.append(time.perf_counter() - start)
    out["reference data term alone (no network)"] = {"seconds_per_iteration": round(float(np.median(times[1:])), 3)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
