"""The linear motion model's own ceiling: MPJPE / PVE of ground-truth windows projected
onto the LMM and decoded again (true c_p, true c_m, true shape), against the explained-
variance threshold. Whatever the encoder does, the LMM body cannot be better than this;
Motion-Comp has to recover the rest.

    python scripts/lmm_ceiling.py --data out/open4d --split val test \
        --thresholds 0.9 0.95 0.98 0.99 -o docs/results/lmm_ceiling.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from tqdm import tqdm

from h4d.data.dataset import Open4DDataset
from h4d.io import write_json_atomic
from h4d.model.lmm import LinearMotionModel
from h4d.data.store import training_pose_windows
from h4d.eval.metrics import mpjpe_mm, pve_mm


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--split", nargs="+", default=["val", "test"])
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.9, 0.95, 0.98, 0.99])
    parser.add_argument("--root-relative", choices=["on", "off", "both"], default="both")
    parser.add_argument("--windows", type=int, default=100, help="first windows of each split")
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    poses, fps, fingerprint = training_pose_windows(args.data)
    modes = {"on": [True], "off": [False], "both": [False, True]}[args.root_relative]
    sets = {}
    for split in args.split:
        ds = Open4DDataset(args.data, split, n_points=1)
        count = min(args.windows, len(ds))
        items = [ds[i] for i in range(count)]
        sets[split] = (
            ds.body,
            {k: torch.stack([it[k] for it in items]) for k in ("poses", "betas", "vertices_naked", "keypoints")},
        )
    rows = []
    for root_relative in modes:
        for threshold in tqdm(args.thresholds, desc=f"root_relative={root_relative}"):
            lmm = LinearMotionModel.fit(
                poses, fps, fingerprint, threshold, threshold, whiten=True, root_relative=root_relative
            )
            row = {
                "threshold": threshold,
                "root_relative": root_relative,
                "num_rot": lmm.num_rot,
                "num_body": lmm.num_body,
            }
            for split, (body, batch) in sets.items():
                c_p, c_m = lmm.project(batch["poses"])
                decoded = lmm.decode(c_p, c_m)  # (W, 30, 72)
                w, t = decoded.shape[:2]
                out = body(
                    betas=batch["betas"][:, None].expand(-1, t, -1).reshape(w * t, -1), pose=decoded.reshape(w * t, -1)
                )
                vertices = out.vertices.reshape(w, t, -1, 3)
                keypoints = out.keypoints.reshape(w, t, -1, 3)
                row[f"{split}_mpjpe_mm"] = float(mpjpe_mm(keypoints, batch["keypoints"]).mean())
                row[f"{split}_pve_mm"] = float(pve_mm(vertices, batch["vertices_naked"]).mean())
            rows.append(row)
            print(json.dumps(row))
    if args.output is not None:
        write_json_atomic(args.output, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
