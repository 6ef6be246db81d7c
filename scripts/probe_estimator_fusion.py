"""Probe: a model's two landmark estimators (encoder.view_landmarks) read every whole cloud
together — 4 turns × 2 networks, each landmark fused by the precision of its votes, as the turns
already are — against the whole-cloud estimator alone, through the whole encoder (feed-forward
recovery on the first windows of a split). RESULTS.md, "What each part of the encoder buys".

    python scripts/probe_estimator_fusion.py --data out/open4d --split test --windows 48 \
        -o docs/results/estimator_fusion_test.json
"""

from __future__ import annotations

import argparse

import torch

from h4d.data.dataset import Open4DDataset
from h4d.errors import InputError
from h4d.eval.recovery import evaluate_model
from h4d.io import write_json_atomic
from h4d.model.checkpoint import load_trained_model
from h4d.paths import shipped_checkpoint


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", default=str(shipped_checkpoint()))
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--windows", type=int, default=48)
    parser.add_argument("-o", "--out", required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, payload = load_trained_model(args.checkpoint)
    if model.encoder is None or model.encoder.view_landmark_net is None:
        raise InputError("the model has no second estimator (encoder.view_landmarks)", args.checkpoint)
    dataset = Open4DDataset(args.data, args.split, n_points=int(payload["config"]["data"]["n_points"]), body=model.body)
    results = {"whole-cloud estimator": evaluate_model(model, stage, dataset, windows=args.windows)}
    both = (model.encoder.landmark_net, model.encoder.view_landmark_net)
    fit_frames = model.fit_frames
    model.fit_frames = lambda points, one_sided=False: fit_frames(points, one_sided, nets=both)
    results["both estimators, fused by precision"] = evaluate_model(model, stage, dataset, windows=args.windows)
    for name, row in results.items():
        print(name, {k: round(v, 2) for k, v in row.items() if isinstance(v, float)})
    write_json_atomic(args.out, {"split": args.split, "windows": args.windows, "results": results})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
