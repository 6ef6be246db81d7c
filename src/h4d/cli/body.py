"""`h4d body ...`: build and inspect SMPL-format body models."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h4d.paths import packaged


def register(subparsers) -> None:
    parser = subparsers.add_parser("body", help="build or inspect the open SMPL-format body model")
    sub = parser.add_subparsers(dest="body_command", metavar="SUBCOMMAND", required=True)

    build = sub.add_parser(
        "build",
        help="build open-smpl and open-smpl-lite from anny's CC0 assets (needs the 'build' extra)",
        description="Samples adult anny phenotypes, poses them into SMPL's T-pose, and writes "
        "open-smpl.npz (6890 vertices), open-smpl-lite.npz and build_report.json.",
    )
    build.add_argument("--out", type=Path, default=packaged("body", "assets"),
                       help="output folder (default: the package's assets folder)")
    build.add_argument("--samples", type=int, default=400, help="anny phenotypes for the shape PCA (default 400)")
    build.add_argument("--seed", type=int, default=0)
    build.add_argument("--lite-vertices", type=int, default=1200, help="vertex count of open-smpl-lite")
    build.set_defaults(func=_build)

    check = sub.add_parser(
        "check",
        help="compare a body with anny itself: joint regressor and posed-vertex errors in mm (needs anny)",
    )
    check.add_argument("body", nargs="?", default="open-smpl", help="open-smpl, open-smpl-lite, or a built .npz")
    check.add_argument("--bodies", type=int, default=4, help="held-out anny phenotypes to compare on")
    check.set_defaults(func=_check)

    info = sub.add_parser("info", help="print a body model's sizes, joints and fingerprint")
    info.add_argument("body", nargs="?", default="open-smpl", help="open-smpl, open-smpl-lite, or a .npz/.pkl path")
    info.set_defaults(func=_info)


def _build(args: argparse.Namespace) -> int:
    from h4d.body.build import build_all

    reports = build_all(args.out, num_samples=args.samples, seed=args.seed, lite_vertices=args.lite_vertices)
    print(json.dumps(reports, indent=2))
    return 0


def _check(args: argparse.Namespace) -> int:
    from h4d.body.check import compare_with_anny

    print(json.dumps(compare_with_anny(args.body, n=args.bodies), indent=2))
    return 0


def _info(args: argparse.Namespace) -> int:
    from h4d.body.model import BodyModel

    body = BodyModel.load(args.body)
    height = body.v_template[:, 1].max() - body.v_template[:, 1].min()
    print(json.dumps({
        "name": body.name, "vertices": body.num_vertices, "faces": int(body.faces.shape[0]),
        "joints": body.num_joints, "betas": body.num_betas, "height_m": round(float(height), 4),
        "posedirs": body.has_posedirs, "fingerprint": body.fingerprint,
    }, indent=2))
    return 0
