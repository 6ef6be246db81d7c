"""`h4d eval`: score trained models on the CMU-Open4D evaluation sets (PROTOCOL.md).

h4d eval CKPT --data D                               # feed-forward recovery on val
h4d eval CKPT --data D --tasks all -o results/       # every task, tables + JSON + noise PNG
h4d eval CKPT --data D --tasks all --quick -o q/     # a few windows per task (minutes; CI)
h4d eval FULL ABL1 ABL2 --data D --tasks ablations -o a/   # the ablation table
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h4d.cli.checks import count, output_path

# --quick: enough to catch a broken model or pipeline in CI (a few minutes on one core)
QUICK = {
    "windows": 2,
    "recovery_windows": 8,
    "surface_frames": 2,
    "depth_size": 128,
    "surface_points": 20_000,
    "per_frame_iterations": 40,
    "runtime_windows": 4,
    "runtime_fit_windows": 1,
    "capture_scale": 0.25,
    "capture_setups": ("4 cameras, room", "1 camera, room"),
    "task_windows": {"captures": 1},
}
QUICK_FIT = {"coarse_iterations": 20, "iterations": 5}  # on top of FitConfig.fast()


def register(subparsers) -> None:
    from h4d.eval.benchmark import EXTRA_TASKS, TASKS

    parser = subparsers.add_parser(
        "eval",
        help="evaluate trained models: recovery, reconstruction, retargeting, completion, prediction, ...",
        description="Scores checkpoints on a dataset folder built by `h4d data build`. The default task, "
        "recovery (feed-forward shape & motion: PVE, MPJPE, PA-MPJPE, acceleration in mm, heading error in "
        "degrees), takes several checkpoints and --mean-pose and prints JSON. Any other task list runs the "
        f"benchmark of PROTOCOL.md on one checkpoint ({', '.join(TASKS)}; 'all' = every one; beyond it, by "
        f"name: {', '.join(EXTRA_TASKS)}: the windows rendered as depth recordings with a room, segmented and "
        "reconstructed) and writes "
        "benchmark.json, benchmark.md (the paper's tables) and noise.png into the -o folder. The task 'ablations' "
        "takes several checkpoints (the full model first, then models trained with one switch off: -LMM, "
        "-Motion c_a, -GRU Enc., -Shape c_a, the per-frame offset decoder) and scores each on the first split: "
        "recovery, the clothed surface and noise robustness (capped like the tasks: --task-windows "
        "reconstruction=N,noise=N); 'all' with several checkpoints includes it.",
    )
    parser.add_argument("checkpoints", nargs="*", type=Path, help="training checkpoints (.pt)")
    parser.add_argument("--data", type=Path, required=True, help="dataset folder written by `h4d data build`")
    parser.add_argument("--tasks", default="recovery", help="comma-separated tasks or 'all' (default recovery)")
    parser.add_argument(
        "--split",
        default=None,
        help="recovery: val, test, test_id or novel (default val); "
        "benchmark: comma-separated splits (default test,test_id,novel)",
    )
    parser.add_argument(
        "--windows", type=count(1), default=None, help="first N windows of each task (default: the protocol's)"
    )
    parser.add_argument(
        "--task-windows", default="", help="per-task caps over --windows, e.g. 'reconstruction=50,noise=10,sequences=5'"
    )
    parser.add_argument(
        "--fit",
        choices=("reference", "fast"),
        default="reference",
        help="auto-decoding protocol of the fitting tasks: the reference (500 iterations from random "
        "codes; ~13 min per window on one CPU core here, BENCHMARKS.md) or the fast variant (encoder init, coarse-to-fine)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"a reduced benchmark: {QUICK['windows']} windows per task, the fast fit, fewer points",
    )
    parser.add_argument(
        "--capture-setups",
        default="",
        help="captures: the camera setups to score, ';'-separated (default all: '4 cameras, room; "
        "2 cameras, room; 1 camera, room; 1 handheld camera, room; 4 cameras, no room')",
    )
    parser.add_argument("--mean-pose", action="store_true", help="recovery: also score the mean-training-pose baseline")
    parser.add_argument(
        "--decode-stages",
        type=count(1, 2),
        nargs="+",
        default=None,
        help="recovery: decode each checkpoint as these stages (1 = LMM poses only; at most the "
        "checkpoint's own stage; default: its own)",
    )
    parser.add_argument(
        "--points",
        type=count(1, 1_000_000),
        default=None,
        help="input points per frame (default: the checkpoint's config)",
    )
    parser.add_argument(
        "--offset-frames",
        type=count(0, 30),
        default=4,
        help="recovery: frames per window whose clothing offsets are decoded and scored in stage 2 "
        "(default 4, evenly spaced; 0 = all 30, several times slower); body metrics use every frame",
    )
    parser.add_argument(
        "-o",
        "--out",
        type=output_path,
        default=None,
        help="recovery: the JSON file to write; benchmark: the folder for its tables and JSON",
    )
    parser.set_defaults(func=_eval)


def _eval(args: argparse.Namespace) -> int:
    import torch

    from h4d.errors import InputError

    torch.set_num_threads(1)  # faster than 2 on a shared 2-core machine (BENCHMARKS.md)
    tasks = _tasks(args.tasks)
    if args.tasks.strip() == "all" and len(args.checkpoints) > 1:
        tasks = tasks + ("ablations",)
    if tasks == ("recovery",) and not args.quick:
        if args.task_windows.strip():
            raise InputError(
                "--task-windows caps the benchmark's tasks (--tasks reconstruction,... or all); "
                "recovery on its own takes --windows"
            )
        return _recovery(args)
    return _benchmark(args, tasks)


def _capture_setups(text: str) -> tuple[str, ...]:
    from h4d.errors import InputError
    from h4d.eval.tasks import CAPTURE_SETUPS

    known = [label for label, *_ in CAPTURE_SETUPS]
    names = tuple(n.strip() for n in text.split(";") if n.strip())
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise InputError(f"--capture-setups: unknown setups {unknown}; choose from {'; '.join(known)}")
    return names


def _tasks(text: str) -> tuple[str, ...]:
    from h4d.errors import InputError
    from h4d.eval.benchmark import EXTRA_TASKS, TASKS

    names: tuple[str, ...] = ()
    for name in (t.strip() for t in text.split(",") if t.strip()):  # 'all' may sit beside a named task
        names += tuple(t for t in (TASKS if name == "all" else (name,)) if t not in names)
    unknown = sorted(set(names) - set(TASKS) - set(EXTRA_TASKS) - {"ablations"})
    if unknown or not names:
        raise InputError(
            f"unknown tasks {unknown or text!r}; choose from {', '.join(TASKS + EXTRA_TASKS)}, ablations or 'all'"
        )
    return names


def _benchmark(args: argparse.Namespace, tasks: tuple[str, ...]) -> int:
    from h4d.errors import InputError
    from h4d.eval.benchmark import run_benchmark
    from h4d.eval.report import markdown, write_report
    from h4d.eval.tasks import TaskOptions
    from h4d.fit.autodecode import FitConfig
    from h4d.io import file_sha256
    from h4d.model.checkpoint import load_trained_model

    if args.mean_pose or args.decode_stages:
        raise InputError("--mean-pose / --decode-stages belong to recovery; the benchmark has its own baselines")
    setups = _capture_setups(args.capture_setups) if args.capture_setups.strip() else None  # before any loading
    ablations = "ablations" in tasks
    tasks = tuple(t for t in tasks if t != "ablations")
    if len(args.checkpoints) != 1 and not ablations or not args.checkpoints:
        raise InputError(
            "the benchmark scores one checkpoint; the ablation table (--tasks ablations or 'all') "
            "takes several, the full model first"
        )
    if args.out is None or args.out.suffix == ".json" or (args.out.exists() and not args.out.is_dir()):
        raise InputError("the benchmark writes a folder of tables: give -o FOLDER", args.out)
    splits = tuple(s.strip() for s in (args.split or "test,test_id,novel").split(",") if s.strip())
    loaded = {str(path): load_trained_model(path) for path in args.checkpoints}
    model, stage, payload = loaded[str(args.checkpoints[0])]
    model.eval()
    fast = args.fit == "fast" or args.quick
    options = TaskOptions(
        fit=FitConfig.fast(**(QUICK_FIT if args.quick else {})) if fast else FitConfig(),
        init="encoder" if fast else "random",
        n_points=args.points or int(payload["config"]["data"]["n_points"]),
    )
    if args.quick:
        for key, value in QUICK.items():
            setattr(options, key, value)
        options.capture_fit = options.fit  # the quick fast fit there too
    if args.windows:
        options.windows = options.recovery_windows = args.windows
    options.task_windows = {**options.task_windows, **_task_windows(args.task_windows)}
    if setups:
        options.capture_setups = setups
    noise = (20,) if args.quick else None
    results = run_benchmark(
        model,
        stage,
        args.data,
        tasks,
        splits,
        options,
        **({"noise_levels": noise} if noise else {}),
        checkpoint=str(args.checkpoints[0]),
    )
    if ablations:
        from h4d.data.windows import NOISE_SIGMAS_MM
        from h4d.eval.ablations import ablation_study

        levels = noise or NOISE_SIGMAS_MM  # Fig. 6's noise study is part of the ablation table
        results["ablations"] = ablation_study(
            {p: (m, s) for p, (m, s, _) in loaded.items()}, args.data, splits[0], options, noise_levels=levels
        )
    results["quick"] = bool(args.quick)
    results["checkpoint_sha256"] = file_sha256(args.checkpoints[0])  # which file, wherever it was
    written = write_report(results, args.out)
    print(markdown(results))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _task_windows(text: str) -> dict[str, int]:
    from h4d.errors import InputError
    from h4d.eval.benchmark import EXTRA_TASKS, TASKS

    caps = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, value = part.partition("=")
        if name not in TASKS + EXTRA_TASKS or not value.isdigit():
            raise InputError(
                f"--task-windows: '{part}' is not TASK=N with TASK one of {', '.join(TASKS + EXTRA_TASKS)}"
            )
        caps[name] = int(value)
    return caps


def _recovery(args: argparse.Namespace) -> int:
    from h4d.data.dataset import Open4DDataset
    from h4d.errors import InputError
    from h4d.eval.recovery import evaluate_mean_pose, evaluate_model, evenly_spaced_frames, mean_training_pose
    from h4d.io import file_sha256, write_text_atomic
    from h4d.model.checkpoint import load_trained_model

    split = args.split or "val"
    if not args.checkpoints and not args.mean_pose:
        raise InputError("give at least one checkpoint or --mean-pose")
    if args.out is not None and args.out.is_dir():
        raise InputError("-o names a folder; give the JSON file to write", args.out)
    results = {}
    body = None
    for path in args.checkpoints:
        model, stage, payload = load_trained_model(path)
        points = args.points or int(payload["config"]["data"]["n_points"])
        dataset = Open4DDataset(args.data, split, n_points=points, body=model.body)
        sha256 = file_sha256(path)
        for decode_stage in args.decode_stages or [stage]:
            if decode_stage > stage:
                raise InputError(f"a stage-{stage} checkpoint cannot decode as stage {decode_stage}", path)
            key = str(path) if args.decode_stages is None else f"{path} (decoded as stage {decode_stage})"
            results[key] = {
                "checkpoint_sha256": sha256,
                "stage": stage,
                "decode_stage": decode_stage,
                "step": int(payload["step"]),
                **evaluate_model(
                    model,
                    decode_stage,
                    dataset,
                    args.windows or 0,
                    offset_frames=evenly_spaced_frames(model.config.num_frames, args.offset_frames),
                ),
            }
        body = model.body
    if args.mean_pose:
        from h4d.body.model import BodyModel

        body = body or BodyModel.load("open-smpl")
        dataset = Open4DDataset(args.data, split, n_points=64, body=body)
        results["mean-pose"] = evaluate_mean_pose(body, dataset, mean_training_pose(args.data), args.windows or 0)
    text = json.dumps({"split": split, "results": results}, indent=2)
    print(text)
    if args.out:
        write_text_atomic(args.out, text + "\n")
    return 0
