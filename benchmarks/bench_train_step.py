"""Where a training step's time goes: data, encoder, decode (LMM / Motion-Comp / Shape-Comp),
skinning, loss, backward, optimizer, per stage of a config, on one thread.

    python benchmarks/bench_train_step.py --data out/open4d [--config cpu] [--reps 5]

Each part is timed with the others' results in hand (forward parts under autograd, as in
training); backward is the whole step's. "step without data" is the objective's forward
(encoder included), backward and the optimizer: what one training step costs once a
DataLoader worker has the batch ready. Data = one `Open4DDataset("train")[i]` per
window of the batch (what a DataLoader worker does). Median over --reps steps after one
warm-up step.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from h4d.data.dataset import Open4DDataset  # noqa: E402
from h4d.model.h4d import H4D  # noqa: E402
from h4d.train.augment import augment_yaw  # noqa: E402
from h4d.data.dataset import collate  # noqa: E402
from h4d.train.config import load_run_config  # noqa: E402
from h4d.train.lmm_fit import fit_lmm_from_dataset  # noqa: E402
from h4d.train.objective import TrainingObjective, stage_parameters  # noqa: E402


def profile_stage(cfg, stage: int, dataset, lmm, reps: int) -> dict:
    torch.manual_seed(0)
    model = H4D(cfg.model, dataset.body, lmm, hierarchy_cache=Path.home() / ".cache" / "h4d")
    objective = TrainingObjective(model, stage)
    named = stage_parameters(model, stage)
    optimizer = torch.optim.Adam([p for _, p in named], lr=1e-4)
    stage_cfg = cfg.train.stage(stage)
    frames = None
    if stage == 2 and 0 < stage_cfg.offset_frames < cfg.model.num_frames:
        frames = torch.arange(stage_cfg.offset_frames) * (cfg.model.num_frames // stage_cfg.offset_frames)
    times: dict[str, list[float]] = {}
    tick = lambda: time.perf_counter()  # noqa: E731
    for rep in range(reps + 1):
        t0 = tick()
        batch = collate([dataset[(rep * stage_cfg.batch_size + i) % len(dataset)] for i in range(stage_cfg.batch_size)])
        if cfg.train.augment_yaw:
            batch = augment_yaw(batch, torch.linspace(-3, 3, stage_cfg.batch_size))
        t1 = tick()
        codes = model.encode(batch.points)
        t2 = tick()
        # decode + loss through the objective's own code path; the encoder is re-run inside,
        # so its time is subtracted
        ids = None
        if 0 < stage_cfg.supervised_vertices < dataset.body.num_vertices:
            ids = torch.randperm(dataset.body.num_vertices)[: stage_cfg.supervised_vertices].sort().values
        losses = objective(
            batch.points,
            batch.betas,
            batch.vertices_naked,
            batch.offsets if stage == 2 else None,
            frames,
            batch.poses,
            ids,
        )
        t3 = tick()
        optimizer.zero_grad(set_to_none=True)
        losses["total"].backward()
        t4 = tick()
        optimizer.step()
        t5 = tick()
        with torch.no_grad():
            codes = codes.detach()
            s0 = tick()
            model.decode(codes, stage=stage, with_clothed=False)
            s1 = tick()
            poses = batch.poses
            b, t = poses.shape[:2]
            model.body(betas=batch.betas[:, None].expand(-1, t, -1).reshape(b * t, -1), pose=poses.reshape(b * t, -1))
            s2 = tick()
        if rep == 0:
            continue  # warm-up
        for key, value in (
            ("data", t1 - t0),
            ("encoder", t2 - t1),
            ("decode+loss", t3 - t2 - (t2 - t1)),
            ("backward", t4 - t3),
            ("optimizer", t5 - t4),
            ("decode (no grad)", s1 - s0),
            ("skinning (no grad)", s2 - s1),
            ("step without data", t5 - t2),
        ):
            times.setdefault(key, []).append(value)
    med = {k: statistics.median(v) for k, v in times.items()}
    batch_size = stage_cfg.batch_size
    return {
        "stage": stage,
        "batch": batch_size,
        "points": cfg.data.n_points,
        **{f"{k} s": round(v, 4) for k, v in med.items()},
        "windows_per_s (step only)": round(batch_size / med["step without data"], 2),
        "windows_per_s (data only, 1 core)": round(batch_size / med["data"], 2),
        "windows_per_s (serial data+step)": round(batch_size / (med["data"] + med["step without data"]), 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="out/open4d")
    ap.add_argument("--config", default="cpu")
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--stages", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = load_run_config(args.config, args.set)
    dataset = Open4DDataset(args.data, "train", cfg.data.n_points, cfg.data.seed)
    lmm = (
        fit_lmm_from_dataset(
            args.data, cfg.lmm.variance_rot, cfg.lmm.variance_body, cfg.lmm.whiten, cfg.lmm.root_relative
        )
        if cfg.model.use_lmm
        else None
    )
    rows = [profile_stage(cfg, s, dataset, lmm, args.reps) for s in args.stages]
    for row in rows:
        print(json.dumps(row))
    print(
        f"\nmachine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f}, torch threads {torch.get_num_threads()}"
    )
    keys = [k for k in rows[0] if k.endswith(" s")]
    print("| stage | batch | " + " | ".join(keys) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in keys) + " |")
    for r in rows:
        print(f"| {r['stage']} | {r['batch']} | " + " | ".join(f"{r[k]:.3f}" for k in keys) + " |")


if __name__ == "__main__":
    main()
