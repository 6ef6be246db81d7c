"""`h4d run`: the main job, end to end on whatever data is at hand.

Build the CMU-Open4D dataset (from ../shared/data when present, else the embedded
default), print its statistics, render a preview filmstrip, and run the shipped trained
model (package data h4d/model/assets/h4d-cpu.pt) on the first evaluation window of each application
(reconstruction, retargeting, temporal completion, future prediction): OUT/report/index.html
with the scores against ground truth, filmstrips, error plots, viewer pages and meshes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h4d.cli.checks import output_path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="main job: build the dataset (shared data or embedded default), run every application with the shipped "
        "model, write a report",
        description="Builds the CMU-Open4D dataset folder into OUT/open4d (reused when its manifest "
        "already matches), writes OUT/open4d/stats.json, renders OUT/preview.png, and writes OUT/report/index.html: "
        "reconstruction, retargeting, temporal completion and future prediction on evaluation windows, scored, "
        "with pictures, 3D viewer pages and meshes (opens offline).",
    )
    p.add_argument(
        "--data", default=None, help="raw data folder (default ../shared/data; the embedded default if absent)"
    )
    p.add_argument("--out", type=output_path, default=Path("out"), help="output folder (default ./out)")
    p.add_argument("--embedded", action="store_true", help="use the embedded default even if shared data exists")
    p.add_argument("--rebuild", action="store_true", help="rebuild the dataset even if one is already there")
    p.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        help="trained model for the applications (default: the shipped model, package data "
        "h4d/model/assets/h4d-cpu.pt)",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from h4d.data.build import BuildConfig, build_dataset
    from h4d.data.dataset import Open4DDataset, window_item, window_title
    from h4d.data.sources import gather_inputs
    from h4d.data.stats import dataset_stats, format_stats
    from h4d.data.store import save_json
    from h4d.errors import InputError
    import torch

    from h4d.api import load_model
    from h4d.paths import find_shared_data
    from h4d.viz.show import window_filmstrip

    torch.set_num_threads(1)
    model = load_model(args.checkpoint)  # before any work: the main job never quietly does less than it says

    data_root = None if args.embedded else find_shared_data(args.data)
    if data_root is None and args.data is not None and not args.embedded:
        raise InputError("raw data folder not found", args.data)
    dataset = args.out / "open4d"
    manifest = dataset / "manifest.json"
    kind = "shared data at " + str(data_root) if data_root else "the embedded default (no shared data found)"
    if manifest.exists() and not args.rebuild and _same_source(manifest, data_root):
        print(f"h4d run: reusing {dataset} (built from {kind}; --rebuild to redo)")
    else:
        print(f"h4d run: building {dataset} from {kind}")
        build_dataset(gather_inputs(data_root, 30.0, "open-smpl"), dataset, BuildConfig())
    stats = dataset_stats(dataset)
    save_json(dataset / "stats.json", stats)
    print(format_stats(stats))
    test_set = Open4DDataset(dataset, "test", n_points=None)
    first = window_item(test_set, 0)
    preview = window_filmstrip(
        first, test_set.body.faces.numpy(), args.out / "preview.png", window_title(first, "test", 0)
    )
    print(f"h4d run: preview of test window 0 -> {preview}")
    import time

    from h4d.eval.showcase import showcase
    from h4d.viz.html_report import write_html_report

    started = time.perf_counter()
    report = args.out / "report"
    sections = showcase(model.network, model.stage, dataset, report, n_points=model.n_points)
    intro = (
        f"H4D ({model.checkpoint.name}, stage {model.stage}) on the first evaluation window of each "
        f"task of {dataset} (built from {kind}), scored against the ground truth. Each sequence opens in the "
        f"3D viewer (viewer/, works offline); meshes are in meshes/. Full benchmark: h4d eval --tasks all."
    )
    page = write_html_report(
        report,
        "h4d run: H4D on real motion",
        intro,
        sections,
        footer=f"written by h4d run in {time.perf_counter() - started:.0f} s of model time",
    )
    headline = "; ".join(f"{s.title}: PVE {next(iter(s.metrics.values()))['pve_mm']:.0f} mm" for s in sections)
    print(f"h4d run: report -> {page} ({headline})")
    return 0


def _same_source(manifest: Path, data_root: Path | None) -> bool:
    """Reuse a built folder only when its manifest says it was built by this h4d, for the
    shipped body, from exactly these input files (content hashes, h4d.data.sources)."""
    from h4d.body.model import BodyModel
    from h4d.data.build import BuildConfig
    from h4d.data.sources import source_description
    from h4d.data.store import FORMAT_VERSION

    try:
        built = json.loads(manifest.read_text())
        same_body = built["body"]["fingerprint"] == BodyModel.load("open-smpl").fingerprint
        same_points = built["points"]["per_frame"] == BuildConfig().n_points  # `h4d run` builds the default
        return (
            same_body
            and same_points
            and built.get("format_version") == FORMAT_VERSION
            and built["source"] == source_description(data_root)
        )
    except (OSError, ValueError, KeyError, TypeError):
        return False
