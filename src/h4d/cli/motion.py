"""`h4d motion import|check`: bring real motion in as SMPL poses, and verify it."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("motion", help="import motion (BVH, ASF/AMC, AMASS, CAPE) as SMPL poses; verify")
    sub = parser.add_subparsers(dest="motion_command", metavar="SUBCOMMAND")
    imp = sub.add_parser("import", help="any supported motion -> npz with poses (T,72), trans (T,3), fps")
    imp.add_argument("path", help="motion file, CAPE folder, or CMU trial id (e.g. 01_01)")
    imp.add_argument("-o", "--output", required=True, help="output .npz")
    imp.add_argument("--fps", type=float, default=30.0, help="output frame rate (default 30)")
    imp.add_argument("--source-fps", type=float, default=None, help="override the source frame rate")
    imp.add_argument("--joint-map", default=None, help="YAML/JSON map SMPL joint -> source joint (unknown skeletons)")
    imp.add_argument("--data", default=None, help="data folder for trial ids (default ../shared/data)")
    imp.add_argument("--body", default="open-smpl", help="target body whose T-pose joints are used")
    imp.add_argument("--reference-frame", type=int, default=None, metavar="N",
                     help="frame N of the source is its T-pose (kept in the clip)")
    imp.add_argument("--tpose", default=None, metavar="FILE",
                     help="a file of the same skeleton whose first frame is its T-pose")
    imp.add_argument("--reference", choices=("auto", "pose", "infer"), default="auto",
                     help="rest alignment: 'pose' from the source's T-pose / rest pose, 'infer' from the skeleton "
                          "and the motion (knee and elbow hinges), 'auto' (default) uses the T-pose when there is "
                          "one or the rest pose looks like one, and infers otherwise")
    imp.set_defaults(func=_import)
    chk = sub.add_parser("check", help="import every data/cmu trial and report retargeting quality")
    chk.add_argument("--data", default=None, help="data folder (default ../shared/data)")
    chk.add_argument("--fps", type=float, default=30.0)
    chk.add_argument("--trials", nargs="*", default=None, help="only these trial ids")
    chk.add_argument("--report", default=None, help="write the markdown report here (e.g. docs/motion.md)")
    chk.set_defaults(func=_check)
    parser.set_defaults(func=lambda args: parser.print_help())


def _rest_joints(body: str):
    from h4d.body.model import BodyModel

    return BodyModel.load(body).rest_joints().detach().cpu().numpy()[0].astype("float64")


def _import(args: argparse.Namespace) -> int:
    import numpy as np

    from h4d.io import save_npz_atomic
    from h4d.motion.clips import load_clip

    clip = load_clip(args.path, args.data, fps=args.fps, rest_joints=_rest_joints(args.body),
                     joint_map=args.joint_map, source_fps=args.source_fps, reference_frame=args.reference_frame,
                     tpose=args.tpose, reference=args.reference)
    save_npz_atomic(
        args.output, poses=clip.poses, trans=clip.trans, fps=np.float32(clip.fps),
        trial=np.str_(clip.trial or ""), subject=np.str_(clip.subject or ""), notes=np.str_("\n".join(clip.notes)),
    )
    print(f"{args.output}: {clip.num_frames} frames at {clip.fps:g} fps ({clip.source})")
    return 0


def _check(args: argparse.Namespace) -> int:
    from h4d.motion.check import bone_error_table, check_all
    from h4d.motion.report import write_report

    results = check_all(args.data, args.fps, args.trials)
    bones = {k: v for k, v in bone_error_table([r for r in results if r.error is None]).items()}
    for label, (mean, mx, _) in bones.items():
        print(f"{label:32s} mean {mean:7.3f} deg  max {mx:7.3f} deg")
    bad = [r for r in results if r.problems]
    for r in bad:
        print(f"{r.trial}: {'; '.join(r.problems)}")
    print(f"{len(results)} trials, {len(bad)} with problems")
    if args.report:
        write_report(results, args.report, args.fps)
        print(f"report: {args.report}")
    return 1 if any(r.error or r.nan for r in results) else 0
