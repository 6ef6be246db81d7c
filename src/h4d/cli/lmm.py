"""`h4d lmm fit`: the Linear Motion Model of a built dataset's training windows."""

from __future__ import annotations

import argparse
from pathlib import Path

from h4d.cli.checks import Ranged, output_path


def register(subparsers) -> None:
    parser = subparsers.add_parser("lmm", help="fit the linear motion model (two PCAs of pose changes)")
    sub = parser.add_subparsers(dest="lmm_command", metavar="LMM_COMMAND")
    parser.set_defaults(func=lambda args: parser.print_help())
    p = sub.add_parser("fit", help="fit on every training window of a dataset folder")
    p.add_argument("--data", type=Path, required=True, help="dataset folder written by `h4d data build`")
    p.add_argument("--config", default="paper", help="config whose lmm.variance_* thresholds are used")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="config overrides")
    p.add_argument(
        "--variance",
        type=Ranged(float, 0.0, 1.0, low_open=True),
        default=None,
        help="explained-variance threshold of both PCAs (overrides the config; paper 0.9)",
    )
    p.add_argument("-o", "--output", type=output_path, required=True, help="output .npz")
    p.add_argument("--plot", type=Path, default=None, help="explained-variance PNG (default: OUTPUT with .png)")
    p.set_defaults(func=_fit)


def _fit(args: argparse.Namespace) -> int:
    import numpy as np

    from h4d.io import check_output_path
    from h4d.model.lmm_plot import plot_explained_variance
    from h4d.train.config import load_run_config
    from h4d.train.lmm_fit import fit_lmm_from_dataset

    check_output_path(args.output)  # before the fit's work
    config = load_run_config(args.config, args.set)
    rot, body = config.lmm.variance_rot, config.lmm.variance_body
    if args.variance is not None:
        rot = body = args.variance
    lmm = fit_lmm_from_dataset(args.data, rot, body, config.lmm.whiten, config.lmm.root_relative)
    lmm.save(args.output)
    plot = args.plot or args.output.with_suffix(".png")
    plot_explained_variance(lmm, plot)
    for name, ratio, count, threshold in (
        ("global orientation", lmm.explained_variance_ratio_rot, lmm.num_rot, rot),
        ("body joints", lmm.explained_variance_ratio_body, lmm.num_body, body),
    ):
        kept = float(np.sum(ratio[:count]))
        print(
            f"{name:>18}: {count:4d} of {ratio.shape[0]} components, explained variance {kept:.4f} (threshold {threshold:g})"
        )
    print(
        f"fitted on {lmm.num_windows} training windows of {lmm.window_length} frames at {lmm.fps:g} fps; "
        f"motion code c_m has {lmm.code_dim} dims"
    )
    print(f"wrote {args.output} and {plot}")
    return 0
