"""Auto-decoding protocols side by side on the same windows: the reference (500 iterations
from N(0, 0.01) codes), the fast variant (encoder init, coarse-to-fine) and feed-forward,
all frames observed, true translation removed; seconds and recovery scores per window.

    python scripts/compare_fit_protocols.py --data out/open4d --windows 0 7 -o fit_protocols.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from h4d.apps.reconstruct import reconstruct_window
from h4d.data.dataset import Open4DDataset
from h4d.eval.scoring import body_scores
from h4d.fit.autodecode import FitConfig
from h4d.io import write_json_atomic
from h4d.model.checkpoint import load_trained_model
from h4d.paths import shipped_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--windows", type=int, nargs="+", default=[0])
    parser.add_argument("--checkpoint", default=str(shipped_checkpoint()))
    parser.add_argument("--protocols", nargs="+", default=["feed-forward", "fast", "reference"])
    parser.add_argument("-o", "--out", required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, _ = load_trained_model(args.checkpoint)
    model.eval()
    dataset = Open4DDataset(args.data, args.split, n_points=None, body=model.body)
    protocols = {
        "feed-forward": (None, "encoder"),
        "fast": (FitConfig.fast(), "encoder"),
        "reference": (FitConfig(), "random"),
    }
    rows = []
    for index in args.windows:
        item = dataset[index]
        for name in args.protocols:
            config, init = protocols[name]
            start = time.perf_counter()
            result = reconstruct_window(
                model,
                list(item["points"].numpy()),
                np.ones(30, bool),
                stage,
                refine=config,
                seed=index,
                known_translation=np.zeros((30, 3)),
                init=init,
                progress=True,
            )
            row = {
                "window": index,
                "protocol": name,
                "seconds": round(time.perf_counter() - start, 1),
                **body_scores(result.vertices_naked, result.keypoints, item["vertices_naked"], item["keypoints"]),
            }
            print(json.dumps(row), flush=True)
            rows.append(row)
            write_json_atomic(args.out, {"checkpoint": args.checkpoint, "split": args.split, "rows": rows})


if __name__ == "__main__":
    main()
