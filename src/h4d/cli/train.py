"""`h4d train`: one training stage of H4D on a built dataset folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from h4d.cli.checks import count, output_path, positive


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train stage 1 (encoders + fixed LMM) or stage 2 (everything) of H4D (or stage 0: a per-point head)",
        description="Train one stage. Stage 2 normally starts from a stage-1 checkpoint (--init). "
        "Stage 0 (configs with model.encoder.part_head, e.g. cpu-parts) pretrains the per-frame "
        "PointNet and the per-point head on single frames before stage 1 (--warm-start from it). "
        "Multi-process: torchrun --nproc_per_node K -m h4d.cli.main train ...",
    )
    p.add_argument(
        "--config",
        default=None,
        help="shipped config (paper, cpu, cpu-parts, tiny) or a YAML path; default: paper, or the run's own on --resume",
    )
    p.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="config overrides, e.g. train.stage1.lr=3e-4 model.encoder.gru_hidden=256",
    )
    p.add_argument("--stage", type=int, choices=(0, 1, 2), required=True)
    p.add_argument("--data", type=Path, required=True, help="dataset folder written by `h4d data build`")
    p.add_argument("--out", type=output_path, required=True, help="run folder (checkpoints, curves, TensorBoard)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last.pt")
    p.add_argument("--init", type=Path, default=None, help="stage-1 checkpoint that initialises stage 2")
    p.add_argument(
        "--warm-start",
        type=Path,
        default=None,
        help="checkpoint of another network: every weight whose name and shape match is copied "
        "(the rest keep their initialisation; both counts are printed), and a per-frame PointNet "
        "made wider or deeper (model.encoder.frame_hidden / frame_pool_width / frame_feature / "
        "frame_layers) starts as the stored one exactly; its LMM is not used",
    )
    p.add_argument("--lmm", type=Path, default=None, help="fitted LMM (.npz from `h4d lmm fit`); default: fit it")
    p.add_argument(
        "--steps",
        type=count(0),
        default=None,
        help="stop at this total optimizer step of the stage (default: the config's budget)",
    )
    p.add_argument("--minutes", type=positive(), default=None, help="stop after this many minutes of this invocation")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    p.set_defaults(func=_train)


def resolve_config(args: argparse.Namespace):
    """--config (+ --set); on --resume without --config, the run folder's own config.yaml."""
    from h4d.train.config import load_run_config

    if args.config is None:
        saved = Path(args.out) / "config.yaml"
        return load_run_config(saved if args.resume and saved.is_file() else "paper", args.set)
    return load_run_config(args.config, args.set)


def _train(args: argparse.Namespace) -> int:
    from h4d.errors import InputError
    from h4d.train.trainer import TrainRequest, train

    if not (Path(args.data) / "manifest.json").is_file():
        raise InputError("not a built dataset folder (no manifest.json); run `h4d data build` first", args.data)
    config = resolve_config(args)
    if args.stage == 2 and args.init is None and not args.resume:
        print("h4d train: note: stage 2 without --init starts from random weights (the paper starts from stage 1)")
    result = train(
        TrainRequest(
            config=config,
            stage=args.stage,
            data_root=args.data,
            out_dir=args.out,
            resume=args.resume,
            init=args.init,
            warm_start=args.warm_start,
            lmm_path=args.lmm,
            max_steps=args.steps,
            max_minutes=args.minutes,
            progress=not args.no_progress,
        )
    )
    print(
        f"stage {args.stage}: stopped at step {result.step}; best validation PVE {result.best_pve_mm:.1f} mm; "
        f"checkpoints {result.last} and {result.best}"
    )
    return 0
