"""Where a landmark model's error comes from, window by window: MPJPE (45 keypoints, pelvis
subtracted) and PVE of
  - true_landmark_fit: the body fitted to the true landmarks (the fit's own floor),
  - frame_fit: the body fitted to the estimated landmarks, frame by frame (before the LMM),
  - final: the decoded codes (the LMM codes fitted to the same landmarks), what `h4d eval` scores,
and the estimator's own landmark error. frame_fit - true_landmark_fit is what the
estimator's error costs through the fit; final - frame_fit what the LMM code step costs.

    python scripts/error_split.py src/h4d/model/assets/h4d-cpu.pt --data out/open4d --split test \
        --windows 10 -o docs/results/error_split_test.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from tqdm import tqdm

from h4d.api import load_model
from h4d.data.dataset import Open4DDataset, collate
from h4d.data.landmarks import landmarks as true_landmarks
from h4d.eval.metrics import mpjpe_mm, pve_mm
from h4d.io import write_json_atomic
from h4d.model.landmark_fit import fit_landmarks

PARTS = ("true_landmark_fit", "frame_fit", "final")


@torch.no_grad()
def split_window(network, stage: int, batch) -> dict[str, float]:
    body, ids = network.body, network.landmark_vertex_ids
    fits, marks, _ = network.fit_frames(batch.points)
    target = true_landmarks(batch.keypoints[0, :, :24], batch.vertices_naked[0], ids)
    truth = fit_landmarks(body, target, ids)
    row = {"landmark_mm": float((marks[0] - target).norm(dim=-1).mean()) * 1000.0}
    for name, fit in (("true_landmark_fit", truth), ("frame_fit", fits[0])):
        out = body.forward_sequence(fit.betas[None], fit.poses[None])
        row[f"{name}_mpjpe_mm"] = float(mpjpe_mm(out.keypoints, batch.keypoints))
        row[f"{name}_pve_mm"] = float(pve_mm(out.vertices, batch.vertices_naked))
    decoded = network.decode(network.encode(batch.points), stage=stage, with_clothed=False)
    row["final_mpjpe_mm"] = float(mpjpe_mm(decoded.keypoints, batch.keypoints))
    row["final_pve_mm"] = float(pve_mm(decoded.vertices_naked, batch.vertices_naked))
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path, help="a model with the landmark estimator (encoder.landmarks)")
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--windows", type=int, default=10, help="the first N stored windows")
    parser.add_argument("-o", "--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = load_model(args.checkpoint)
    if model.network.encoder is None or model.network.encoder.landmark_net is None:
        parser.error(f"{args.checkpoint}: not a landmark model (encoder.landmarks is off)")
    dataset = Open4DDataset(args.data, args.split, n_points=model.n_points)
    rows = []
    for index in tqdm(range(min(args.windows, len(dataset))), desc="windows", unit="window"):
        rows.append({"window": index, **split_window(model.network, model.stage, collate([dataset[index]]))})
    keys = [k for k in rows[0] if k != "window"]
    mean = {k: sum(r[k] for r in rows) / len(rows) for k in keys}
    for part in PARTS:
        print(f"{part:>18}: MPJPE {mean[f'{part}_mpjpe_mm']:.1f}  PVE {mean[f'{part}_pve_mm']:.1f} mm")
    print(f"{'landmarks':>18}: {mean['landmark_mm']:.1f} mm (all {model.network.encoder.landmark_net.num_landmarks})")
    if args.out:
        write_json_atomic(
            args.out, {"checkpoint": str(args.checkpoint), "split": args.split, "mean": mean, "windows": rows}
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
