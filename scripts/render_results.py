"""Filmstrips of a trained model's reconstruction on the first window of each evaluation set
(docs/results/reconstruction_<split>.png): input points, ground truth, decoded clothed and
naked bodies, viewed from the input's own heading.

    python scripts/render_results.py src/h4d/model/assets/h4d-cpu.pt --data out/open4d --out docs/results
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from h4d.data.dataset import Open4DDataset, window_title
from h4d.eval.recovery import reconstruct_window
from h4d.model.checkpoint import load_trained_model
from h4d.viz.reconstruction import reconstruction_filmstrip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--splits", nargs="+", default=["test", "test_id", "novel"])
    parser.add_argument("--window", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/results"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, payload = load_trained_model(args.checkpoint)
    points = int(payload["config"]["data"]["n_points"])
    for split in args.splits:
        dataset = Open4DDataset(args.data, split, n_points=points, body=model.body)
        result = reconstruct_window(model, stage, dataset, args.window)
        title = (
            f"{window_title(result['item'], split, args.window)}: "
            f"PVE {result['pve_mm']:.0f} mm, MPJPE {result['mpjpe_mm']:.0f} mm"
        )
        png = reconstruction_filmstrip(
            result["item"], result, model.body.faces.numpy(), args.out / f"reconstruction_{split}.png", title
        )
        print(
            f"{split} window {args.window}: PVE {result['pve_mm']:.0f} mm, MPJPE {result['mpjpe_mm']:.0f} mm -> {png}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
