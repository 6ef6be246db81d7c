"""`h4d body ...`: build and inspect SMPL-format body models."""

from __future__ import annotations

import argparse
import json

from h4d.cli.checks import SEED, count, output_path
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
    build.add_argument(
        "--out",
        type=output_path,
        default=packaged("body", "assets"),
        help="output folder (default: the package's assets folder)",
    )
    build.add_argument(
        "--samples", type=count(2, 100_000), default=400, help="anny phenotypes for the shape PCA (default 400)"
    )
    build.add_argument("--seed", type=SEED, default=0)
    build.add_argument(
        "--lite-vertices", type=count(100, 1_000_000), default=1200, help="vertex count of open-smpl-lite"
    )
    build.set_defaults(func=_build)

    check = sub.add_parser(
        "check", help="compare a body with anny itself: joint regressor and posed-vertex errors in mm (needs anny)"
    )
    check.add_argument("body", nargs="?", default="open-smpl", help="open-smpl, open-smpl-lite, or a built .npz")
    check.add_argument("--bodies", type=count(1, 10_000), default=4, help="held-out anny phenotypes to compare on")
    check.set_defaults(func=_check)

    info = sub.add_parser("info", help="print a body model's sizes, joints and fingerprint")
    info.add_argument("body", nargs="?", default="open-smpl", help="open-smpl, open-smpl-lite, or a .npz/.pkl path")
    info.set_defaults(func=_info)

    export = sub.add_parser(
        "export",
        help="write a body for other SMPL tools (smplx, aitviewer, ...)",
        description="--format smplx writes OUT/smpl/SMPL_NEUTRAL.pkl: plain numpy arrays (no "
        "chumpy) in SMPL's keys, loadable with smplx.create(OUT, model_type='smpl') or "
        "smplx.SMPL(model_path=OUT/smpl), so SMPL code runs on open-smpl with no licence.",
    )
    export.add_argument("body", nargs="?", default="open-smpl", help="open-smpl, open-smpl-lite, or a .npz/.pkl path")
    export.add_argument("--format", choices=("smplx",), default="smplx")
    export.add_argument("-o", "--out", type=output_path, required=True, help="output folder")
    export.set_defaults(func=_export)


def _build(args: argparse.Namespace) -> int:
    from h4d.body.build import build_all

    reports = build_all(args.out, num_samples=args.samples, seed=args.seed, lite_vertices=args.lite_vertices)
    print(json.dumps(reports, indent=2))
    return 0


def _check(args: argparse.Namespace) -> int:
    from h4d.body.check import compare_with_anny

    print(json.dumps(compare_with_anny(args.body, n=args.bodies), indent=2))
    return 0


def _export(args: argparse.Namespace) -> int:
    import pickle

    import numpy as np

    from h4d.body.files import REQUIRED_KEYS, load_body_arrays
    from h4d.errors import InputError
    from h4d.io import write_bytes_atomic

    if args.out.exists() and not args.out.is_dir():
        raise InputError("-o must be a folder", args.out)
    arrays, name = load_body_arrays(args.body)
    # SMPL's own key set and dtypes (smplx reads these and nothing else)
    payload = {key: arrays[key] for key in REQUIRED_KEYS}
    payload["kintree_table"] = payload["kintree_table"].astype(np.int64)
    payload["f"] = payload["f"].astype(np.uint32)
    target = args.out / "smpl" / "SMPL_NEUTRAL.pkl"
    target.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(target, pickle.dumps(payload, protocol=2))
    print(f"h4d body export: {name} as {target} (smplx.create('{args.out}', model_type='smpl'))")
    return 0


def _info(args: argparse.Namespace) -> int:
    from h4d.body.model import BodyModel

    body = BodyModel.load(args.body)
    height = body.v_template[:, 1].max() - body.v_template[:, 1].min()
    print(
        json.dumps(
            {
                "name": body.name,
                "vertices": body.num_vertices,
                "faces": int(body.faces.shape[0]),
                "joints": body.num_joints,
                "betas": body.num_betas,
                "height_m": round(float(height), 4),
                "posedirs": body.has_posedirs,
                "fingerprint": body.fingerprint,
            },
            indent=2,
        )
    )
    return 0
