"""`h4d eval ...`: score trained models on the CMU-Open4D evaluation sets."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser("eval", help="evaluate trained models (shape & motion recovery)")
    sub = parser.add_subparsers(dest="eval_command", metavar="TASK", required=True)
    p = sub.add_parser(
        "recovery",
        help="feed-forward shape & motion recovery: PVE, MPJPE, PA-MPJPE, acceleration (mm), heading error (deg)",
        description="Encodes each window's points and scores the decoded naked body. Give one or more "
        "checkpoints and/or --mean-pose for the trivial baseline.",
    )
    p.add_argument("checkpoints", nargs="*", type=Path, help="training checkpoints (.pt)")
    p.add_argument("--data", type=Path, required=True, help="dataset folder written by `h4d data build`")
    p.add_argument("--split", default="val", help="val, test, test_id or novel (default val)")
    p.add_argument("--windows", type=int, default=0, help="first N windows of the split (default all)")
    p.add_argument("--mean-pose", action="store_true", help="also score the mean-training-pose baseline")
    p.add_argument("--decode-stages", type=int, nargs="+", default=None,
                   help="decode each checkpoint as these stages (1 = LMM poses only; at most the "
                   "checkpoint's own stage; default: its own)")
    p.add_argument("--points", type=int, default=None, help="input points per frame (default: the checkpoint's config)")
    p.add_argument("--offset-frames", type=int, default=4,
                   help="frames per window whose clothing offsets are decoded and scored in stage 2 (default 4, "
                   "evenly spaced; 0 = all 30, several times slower); the naked-body metrics use every frame")
    p.add_argument("-o", "--out", type=Path, default=None, help="write the results as JSON")
    p.set_defaults(func=_recovery)


def _recovery(args: argparse.Namespace) -> int:
    import torch

    from h4d.data.dataset import Open4DDataset
    from h4d.errors import InputError
    from h4d.eval.recovery import evaluate_mean_pose, evaluate_model, evenly_spaced_frames, mean_training_pose
    from h4d.model.checkpoint import load_trained_model
    from h4d.io import write_text_atomic

    if not args.checkpoints and not args.mean_pose:
        raise InputError("give at least one checkpoint or --mean-pose")
    if args.points is not None and args.points < 1:
        raise InputError(f"--points must be >= 1, got {args.points}")
    if args.windows < 0 or args.offset_frames < 0:
        raise InputError("--windows and --offset-frames must be >= 0")
    if args.out is not None and args.out.is_dir():
        raise InputError("-o names a folder; give the JSON file to write", args.out)
    torch.set_num_threads(1)  # faster than 2 on a shared 2-core machine (BENCHMARKS.md)
    results = {}
    body = None
    for path in args.checkpoints:
        model, stage, payload = load_trained_model(path)
        points = args.points or int(payload["config"]["data"]["n_points"])
        dataset = Open4DDataset(args.data, args.split, n_points=points, body=model.body)
        for decode_stage in args.decode_stages or [stage]:
            if decode_stage > stage:
                raise InputError(f"a stage-{stage} checkpoint cannot decode as stage {decode_stage}", path)
            key = str(path) if args.decode_stages is None else f"{path} (decoded as stage {decode_stage})"
            results[key] = {"stage": stage, "decode_stage": decode_stage, "step": int(payload["step"]),
                            **evaluate_model(model, decode_stage, dataset, args.windows,
                                             offset_frames=evenly_spaced_frames(model.config.num_frames, args.offset_frames))}
        body = model.body
    if args.mean_pose:
        from h4d.body.model import BodyModel

        body = body or BodyModel.load("open-smpl")
        dataset = Open4DDataset(args.data, args.split, n_points=64, body=body)
        results["mean-pose"] = evaluate_mean_pose(body, dataset, mean_training_pose(args.data), args.windows)
    text = json.dumps({"split": args.split, "results": results}, indent=2)
    print(text)
    if args.out:
        write_text_atomic(args.out, text + "\n")
    return 0
