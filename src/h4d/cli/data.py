"""`h4d data build|stats|show|captures|download`: the CMU-Open4D dataset folder and its renderings."""

from __future__ import annotations

import argparse
from pathlib import Path

from h4d.cli.checks import FRAME_RATE, SEED, THREADS, between, count, output_path, positive


def register(subparsers) -> None:
    parser = subparsers.add_parser("data", help="build, inspect and render the CMU-Open4D dataset")
    sub = parser.add_subparsers(dest="data_command", metavar="DATA_COMMAND")
    parser.set_defaults(func=lambda args: parser.print_help())

    p = sub.add_parser("build", help="write a dataset folder (PROTOCOL.md)")
    p.add_argument("--data", default=None, help="raw data folder (default ../shared/data; embedded default if absent)")
    p.add_argument(
        "--out",
        required=True,
        type=output_path,
        help="dataset folder to write: new, empty, or an earlier h4d dataset (replaced whole at the end)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace --out even when it holds files that are not an h4d dataset (they are deleted)",
    )
    p.add_argument("--fps", type=FRAME_RATE, default=30.0)
    p.add_argument("--body", default="open-smpl")
    p.add_argument("--embedded", action="store_true", help="use the embedded default even if shared data exists")
    p.add_argument(
        "--points", type=count(1, 1_000_000), default=8192, help="stored points per frame of the evaluation windows"
    )
    p.add_argument(
        "--threads",
        type=THREADS,
        default=1,
        help="torch threads (default 1: the work is many small ops, and extra threads on a busy "
        "machine made it several times slower)",
    )
    p.set_defaults(func=_build)

    p = sub.add_parser("stats", help="clips, frames, windows per split, hours; writes DIR/stats.json")
    p.add_argument("root", type=Path)
    p.set_defaults(func=_stats)

    p = sub.add_parser("show", help="render a window as a filmstrip (points, naked, clothed)")
    p.add_argument("root", type=Path)
    p.add_argument("--split", default="test")
    p.add_argument("--window", type=count(0), default=0)
    p.add_argument("--frames", type=count(1, 30), default=6, help="frames shown, evenly spaced over the window")
    p.add_argument(
        "--yaw",
        type=between(-360.0, 360.0),
        default=None,
        help="turn the view about the vertical axis (degrees; default: face the body's frame-0 heading)",
    )
    p.add_argument("-o", "--out", type=output_path, required=True)
    p.set_defaults(func=_show)

    p = sub.add_parser(
        "captures",
        help="render stored windows as depth recordings: a room, 1-4 depth cameras, sensor noise (16-bit PNGs)",
    )
    p.add_argument("root", type=Path, help="dataset folder written by `h4d data build`")
    p.add_argument("--split", default="test", choices=("test", "test_id", "novel", "val"))
    p.add_argument("--windows", type=count(1), default=4, help="the first N windows of the split (default 4)")
    p.add_argument("--views", type=count(1, 8), default=4, help="depth cameras around the person (default 4)")
    p.add_argument("--sensor", default="azure-nfov", choices=("azure-nfov", "kinect-v2"))
    p.add_argument("--no-room", action="store_true", help="the person alone: no floor, walls or furniture")
    p.add_argument(
        "--handheld",
        action="store_true",
        help="the cameras are carried, not mounted: a slow sideways walk, bob, tremor (per-frame poses)",
    )
    p.add_argument("--scale", type=between(0.05, 2.0), default=1.0, help="image size factor (default 1)")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument(
        "-o", "--out", type=output_path, required=True, help="folder of capture folders, one per window (SPLIT-INDEX)"
    )
    p.set_defaults(func=_captures)

    download = sub.add_parser("download", help="fetch raw motion capture (needs internet)")
    download.set_defaults(func=lambda args: download.print_help())
    _add_download_cmu(download.add_subparsers(dest="download_source", metavar="SOURCE"))


def _build(args: argparse.Namespace) -> int:
    import time

    import torch

    from h4d.data.build import BuildConfig, build_dataset, check_build_config, check_replaceable
    from h4d.data.sources import gather_inputs
    from h4d.errors import InputError
    from h4d.paths import find_shared_data

    config = BuildConfig(n_points=args.points)
    check_build_config(config)  # before the minutes of retargeting and garment fitting
    check_replaceable(args.out, args.force)
    root = None if args.embedded else find_shared_data(args.data)
    if root is None and args.data is not None and not args.embedded:
        raise InputError("raw data folder not found", args.data)
    torch.set_num_threads(args.threads)
    print(f"h4d data build: using {'shared data at ' + str(root) if root else 'the embedded default (no shared data)'}")
    t0 = time.time()
    inputs = gather_inputs(root, args.fps, args.body)
    manifest = build_dataset(inputs, args.out, config, force=args.force)
    c = manifest["counts"]
    size = sum(p.stat().st_size for p in Path(args.out).rglob("*") if p.is_file()) / 2**20
    print(
        f"wrote {args.out} in {time.time() - t0:.0f} s ({size:.0f} MB): clips {c['clips']}, windows {c['windows']}, "
        f"identities {c['identities']}"
    )
    return 0


def _stats(args: argparse.Namespace) -> int:
    from h4d.data.stats import dataset_stats, format_stats
    from h4d.data.store import save_json

    stats = dataset_stats(args.root)
    print(format_stats(stats))
    save_json(args.root / "stats.json", stats)
    return 0


def _captures(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from h4d.data.captures import CaptureConfig, render_recording, write_capture
    from h4d.data.dataset import Open4DDataset
    from h4d.errors import InputError

    if args.out.exists() and not args.out.is_dir():
        raise InputError("-o must be a folder (it holds one capture folder per window)", args.out)
    config = CaptureConfig(
        views=args.views, sensor=args.sensor, room=not args.no_room, size_scale=args.scale, handheld=args.handheld
    )
    dataset = Open4DDataset(args.root, args.split, n_points=None)
    windows = min(args.windows, len(dataset))
    faces = dataset.body.faces.numpy()
    fps = float(dataset.manifest.get("fps", 30.0))
    bar = tqdm(total=windows * 30, desc="captures", unit="frame")
    for index in range(windows):
        item = dataset[index]
        world = (item["vertices_clothed"] + item["trans"][:, None]).numpy()
        capture = render_recording(
            world, faces, config, seed=args.seed * 100_003 + index, fps=fps, progress=lambda: bar.update(1)
        )
        source = {
            "dataset": str(args.root.resolve()),
            "split": args.split,
            "window": index,
            "seed": args.seed,
            "views": args.views,
            "sensor": args.sensor,
            "room": not args.no_room,
            "handheld": args.handheld,
        }
        write_capture(
            args.out / f"{args.split}-{index:04d}",
            capture.depth,
            capture.cameras,
            fps,
            capture.mask,
            source,
            paths=capture.paths,
        )
    bar.close()
    print(f"wrote {windows} captures of {args.views} cameras into {args.out}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from h4d.data.dataset import Open4DDataset, window_item, window_title
    from h4d.errors import InputError
    from h4d.viz.show import window_filmstrip

    if args.out.is_dir():
        raise InputError("-o names a folder; give the PNG file to write", args.out)

    dataset = Open4DDataset(args.root, args.split, n_points=None)  # every stored point, whatever the build's --points
    item = window_item(dataset, args.window)
    window_filmstrip(
        item,
        dataset.body.faces.numpy(),
        args.out,
        window_title(item, args.split, args.window),
        n_frames=args.frames,
        yaw_deg=args.yaw,
    )
    print(f"wrote {args.out}")
    return 0


def _add_download_cmu(subparsers) -> argparse.ArgumentParser:
    """Add `cmu` to a `download` sub-command group (used by `h4d data download`)."""
    parser = subparsers.add_parser("cmu", help="CMU mocap ASF/AMC trials from mocap.cs.cmu.edu")
    parser.add_argument("--subjects", nargs="+", required=True, help="subject numbers, e.g. 01 02")
    parser.add_argument("--trials", nargs="*", default=None, help="only these trial ids (e.g. 01_01)")
    parser.add_argument("--dest", default="data", help="data folder (files go to <dest>/cmu/asfamc; default ./data)")
    parser.add_argument(
        "--base-url", default=None, help="server with <SS>/<SS>_<TT>.amc and <SS>/<SS>.asf (default: mocap.cs.cmu.edu)"
    )
    parser.add_argument("--timeout", type=positive(3600.0), default=30.0)
    parser.add_argument("--overwrite", action="store_true")
    parser.set_defaults(func=_download_cmu)
    return parser


def _download_cmu(args: argparse.Namespace) -> int:
    from h4d.motion.download import DEFAULT_BASE_URL, download_cmu

    paths = download_cmu(
        args.subjects, args.dest, args.trials, args.base_url or DEFAULT_BASE_URL, args.timeout, args.overwrite
    )
    print(f"downloaded {len(paths)} files into {Path(args.dest) / 'cmu' / 'asfamc'}")
    return 0
