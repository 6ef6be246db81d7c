"""`h4d landmarks cache|train|eval|attach`: the dense per-frame landmark estimator.

h4d landmarks cache --data out/open4d --out out/open4d-frames --frames 60000
h4d landmarks train --cache out/open4d-frames --data out/open4d --out runs/landmarks --steps 4000
h4d landmarks eval runs/landmarks/best.pt --data out/open4d --split test
h4d landmarks attach checkpoints/h4d-cpu-v1.pt runs/landmarks/best.pt -o runs/h4d-landmarks.pt
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h4d.cli.checks import SEED, THREADS, between, count, output_path, positive


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "landmarks", help="the dense per-frame landmark estimator: cache, train, eval, attach"
    )
    sub = parser.add_subparsers(dest="landmarks_command", metavar="LANDMARKS_COMMAND")
    parser.set_defaults(func=lambda args: parser.print_help())

    p = sub.add_parser("cache", help="write the per-frame training cache of a built dataset (train split only)")
    p.add_argument("--data", type=Path, required=True, help="dataset folder written by `h4d data build`")
    p.add_argument("--out", type=output_path, required=True, help="cache folder to write")
    p.add_argument(
        "--frames", type=count(1, 100_000_000), default=60_000, help="frames to draw (default 60000: ~3 min, ~0.9 GB)"
    )
    p.add_argument(
        "--points", type=count(1, 1_000_000), default=2048, help="stored points per frame (training draws a subset)"
    )
    p.add_argument(
        "--frames-per-window", type=count(1, 30), default=4, help="frames drawn from each random training window"
    )
    p.add_argument("--seed", type=SEED, default=0, help="a new seed draws new windows, identities and points")
    p.add_argument(
        "--recombine",
        type=between(0.0, 1.0),
        default=0.0,
        help="probability of each limb (legs, arms, head) taking another training frame's rotations (default 0)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing cache")
    p.set_defaults(func=_cache)

    p = sub.add_parser("train", help="train the estimator from a cache (validates on the dataset's val windows)")
    p.add_argument("--cache", type=Path, required=True)
    p.add_argument("--data", type=Path, required=True, help="the dataset (its val windows)")
    p.add_argument(
        "--out", type=output_path, required=True, help="run folder: last.pt, best.pt, history.json, tensorboard/"
    )
    p.add_argument("--steps", type=count(1), default=None, help="total steps (default 3500; may change on --resume)")
    p.add_argument("--minutes", type=positive(), default=None, help="stop after this many minutes of this invocation")
    p.add_argument("--batch", type=count(1, 65_536), default=None, help="frames per step (default 32)")
    p.add_argument("--lr", type=positive(10.0), default=None, help="Adam learning rate before the decay (default 3e-3)")
    p.add_argument(
        "--init",
        type=Path,
        default=None,
        help="start from this estimator checkpoint's weights (a new optimiser and schedule: a warm restart)",
    )
    p.add_argument(
        "--mirror",
        type=between(0.0, 1.0),
        default=None,
        help="probability of a frame's left-right mirror image (default 0; 0.5 doubles the poses)",
    )
    p.add_argument(
        "--tilt",
        type=between(0.0, 90.0),
        default=None,
        help="turn each frame about a random horizontal axis by up to this (deg)",
    )
    p.add_argument(
        "--view",
        type=between(0.0, 1.0),
        default=None,
        help="probability of a frame seen by one depth camera only: the points a random viewpoint sees (default 0)",
    )
    p.add_argument(
        "--val-one-view",
        action="store_true",
        help="validate (and choose best.pt) on what one depth camera sees of each val frame, "
        "for an estimator of one-sided input",
    )
    p.add_argument(
        "--point-widths",
        type=widths,
        default=None,
        help="the per-point layers' widths before the pool, comma-separated (default 64,128)",
    )
    p.add_argument("--global-width", type=count(1, 65_536), default=None, help="the pooled descriptor (default 256)")
    p.add_argument("--head-widths", type=widths, default=None, help="the per-point head's widths (default 256,128)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last.pt, with its own config (only --steps may change)",
    )
    p.add_argument("--threads", type=THREADS, default=1, help="torch threads (default 1)")
    p.set_defaults(func=_train)

    p = sub.add_parser("eval", help="score an estimator on stored windows (24-joint MPJPE, landmark error)")
    p.add_argument("checkpoint", type=Path)
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test", choices=("val", "test", "test_id", "novel"))
    p.add_argument("--windows", type=count(1), default=100)
    p.add_argument("--points", type=count(1, 1_000_000), default=1024)
    p.add_argument(
        "--one-view",
        action="store_true",
        help="score each frame as one depth camera sees it (the points a seeded random viewpoint sees)",
    )
    p.add_argument("-o", "--output", type=output_path, default=None, help="JSON file for the scores")
    p.set_defaults(func=_eval)

    p = sub.add_parser("attach", help="an H4D checkpoint whose per-frame poses and shape come from the estimator")
    p.add_argument("model", type=Path, help="trained H4D checkpoint (e.g. checkpoints/h4d-cpu-v1.pt)")
    p.add_argument("estimator", type=Path, help="landmark estimator checkpoint (best.pt of `landmarks train`)")
    p.add_argument("-o", "--output", type=output_path, required=True)
    p.add_argument("--lmm", type=Path, default=None, help="replace the LMM (.npz from `h4d lmm fit`)")
    p.add_argument(
        "--view-estimator",
        type=Path,
        default=None,
        help="a second estimator for one-sided input (depth recordings, spatial completion): "
        "one trained with `landmarks train --view`",
    )
    p.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="config overrides, e.g. model.use_motion_comp=false"
    )
    p.set_defaults(func=_attach)


def widths(text: str) -> tuple[int, ...]:
    """'64,128' -> (64, 128): layer widths, each 1..65536."""
    try:
        values = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"widths are comma-separated integers, got {text!r}") from None
    if not values or min(values) < 1 or max(values) > 65_536:
        raise argparse.ArgumentTypeError(f"widths must be 1..65536, got {text!r}")
    return values


def _cache(args: argparse.Namespace) -> int:
    from h4d.data.frame_cache import build_frame_cache
    from h4d.errors import InputError

    if not (args.data / "manifest.json").is_file():
        raise InputError("not a built dataset folder (no manifest.json); run `h4d data build` first", args.data)
    out = build_frame_cache(
        args.data,
        args.out,
        args.frames,
        args.points,
        args.seed,
        args.frames_per_window,
        force=args.force,
        recombine=args.recombine,
    )
    print(f"wrote {out}")
    return 0


def _train(args: argparse.Namespace) -> int:
    import torch

    from h4d.errors import InputError
    from h4d.data.frame_cache import FrameAugment
    from h4d.model.landmark_net import LandmarkNetConfig
    from h4d.train.landmarks import LandmarkTrainConfig, stored_train_config, train_landmarks

    torch.set_num_threads(args.threads)
    if args.resume:
        fixed = {
            "--batch": args.batch,
            "--lr": args.lr,
            "--init": args.init,
            "--mirror": args.mirror,
            "--tilt": args.tilt,
            "--view": args.view,
            "--val-one-view": args.val_one_view or None,
            "--point-widths": args.point_widths,
            "--global-width": args.global_width,
            "--head-widths": args.head_widths,
        }
        given = [name for name, value in fixed.items() if value is not None]
        if given:
            raise InputError(
                f"--resume continues the run's own config: only --steps may change (not {', '.join(given)})"
            )
        config = stored_train_config(args.out, args.steps)
    else:
        changes = {
            k: v for k, v in (("steps", args.steps), ("batch_size", args.batch), ("lr", args.lr)) if v is not None
        }
        config = LandmarkTrainConfig(**changes)
        if args.init is not None:
            config.init = str(args.init)
        config.val_one_view = args.val_one_view
        if args.point_widths is not None or args.global_width is not None or args.head_widths is not None:
            # a wider network than --init's starts as its exact function (h4d.model.widen)
            config.net = LandmarkNetConfig(
                point_widths=args.point_widths or config.net.point_widths,
                global_width=args.global_width or config.net.global_width,
                head_widths=args.head_widths or config.net.head_widths,
                local_k=config.net.local_k,
            )
        if args.mirror is not None or args.tilt is not None or args.view is not None:
            config.augment = FrameAugment(
                yaw=config.augment.yaw,
                scale=config.augment.scale,
                noise_m=config.augment.noise_m,
                mirror=config.augment.mirror if args.mirror is None else args.mirror,
                tilt_deg=config.augment.tilt_deg if args.tilt is None else args.tilt,
                view=config.augment.view if args.view is None else args.view,
            )
    result = train_landmarks(config, args.cache, args.data, args.out, resume=args.resume, minutes=args.minutes)
    print(
        f"stopped at step {result['step']}; best val landmark error {result['best_landmark_mm']:.1f} mm; "
        f"{args.out / 'best.pt'}"
    )
    return 0


def _eval(args: argparse.Namespace) -> int:
    from h4d.io import check_output_path, write_json_atomic
    from h4d.train.landmarks import evaluate_landmark_net

    if args.output is not None:
        check_output_path(args.output)
    scores = evaluate_landmark_net(
        args.checkpoint, args.data, args.split, args.windows, args.points, one_view=args.one_view
    )
    print(json.dumps(scores, indent=1))
    if args.output is not None:
        write_json_atomic(args.output, scores)
    return 0


def _attach(args: argparse.Namespace) -> int:
    from h4d.io import check_output_path
    from h4d.train.landmarks import attach_landmarks

    check_output_path(args.output)
    info = attach_landmarks(args.model, args.estimator, args.output, args.lmm, args.set, args.view_estimator)
    print(f"wrote {info['out']}: {info['kept']} weights kept, motion code of {info['code_dim']} dims")
    if info["untrained"]:
        print(
            f"untrained (initialised): {', '.join(info['untrained'][:8])}{' ...' if len(info['untrained']) > 8 else ''}"
        )
    return 0
