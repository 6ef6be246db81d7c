"""`h4d motion import|check`: bring real motion in as SMPL poses, and verify it."""

from __future__ import annotations

import argparse
import sys

from h4d.cli.checks import FRAME_RATE, count, output_path, positive


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("motion", help="import motion (BVH, ASF/AMC, AMASS, CAPE) as SMPL poses; verify")
    sub = parser.add_subparsers(dest="motion_command", metavar="SUBCOMMAND")
    imp = sub.add_parser(
        "import",
        help="any supported motion -> npz with poses (T,72), trans (T,3), fps",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="joint maps (--joint-map, YAML or JSON) for skeletons the built-in maps do not fit:\n"
        "  keys are SMPL joints, values source joint names (case-insensitive); required: pelvis,\n"
        "  left_hip, right_hip, left_knee, right_knee, left_ankle, right_ankle. SMPL joints: "
        + ", ".join(_smpl_joint_names())
        + ".\n"
        "  A BVH End Site is the source joint '<parent>_end'. Optional 'aim:' section: SMPL joint ->\n"
        "  source joint its bone points to. Unmapped joints keep their rest pose against their parent\n"
        "  (the importer warns). Example: README.md, 'Joint maps'.",
    )
    imp.add_argument("path", help="motion file, CAPE folder, or CMU trial id (e.g. 01_01)")
    imp.add_argument("-o", "--output", type=output_path, required=True, help="output .npz")
    imp.add_argument("--fps", type=FRAME_RATE, default=30.0, help="output frame rate (default 30)")
    imp.add_argument("--source-fps", type=positive(10_000.0), default=None, help="override the source frame rate")
    imp.add_argument("--joint-map", default=None, help="YAML/JSON map SMPL joint -> source joint (unknown skeletons)")
    imp.add_argument("--data", default=None, help="data folder for trial ids (default ../shared/data)")
    imp.add_argument("--body", default="open-smpl", help="target body whose T-pose joints are used")
    imp.add_argument(
        "--reference-frame",
        type=count(0),
        default=None,
        metavar="N",
        help="frame N of the source is its T-pose (kept in the clip)",
    )
    imp.add_argument(
        "--tpose", default=None, metavar="FILE", help="a file of the same skeleton whose first frame is its T-pose"
    )
    imp.add_argument(
        "--reference",
        choices=("auto", "pose", "infer"),
        default="auto",
        help="rest alignment: 'pose' from the source's T-pose / rest pose, 'infer' from the skeleton "
        "and the motion (knee and elbow hinges), 'auto' (default) uses the T-pose when there is "
        "one or the rest pose looks like one, and infers otherwise",
    )
    imp.set_defaults(func=_import)
    cmp_ = sub.add_parser(
        "compare", help="two files of the same motion (other rigs or formats): per-joint difference of their SMPL poses"
    )
    cmp_.add_argument("a", help="motion file or CMU trial id")
    cmp_.add_argument("b", help="motion file or CMU trial id")
    cmp_.add_argument("--fps", type=FRAME_RATE, default=30.0, help="rate both are compared at (default 30)")
    cmp_.add_argument("--offset", type=count(0), default=0, help="frames of b to skip before frame 0 of a (at --fps)")
    cmp_.add_argument("--joint-map-a", default=None, help="joint map for a (see `motion import --help`)")
    cmp_.add_argument("--joint-map-b", default=None, help="joint map for b")
    cmp_.add_argument("--data", default=None, help="data folder for trial ids (default ../shared/data)")
    cmp_.add_argument("--json", default=None, help="also write the table as JSON here")
    cmp_.set_defaults(func=_compare)
    show = sub.add_parser("show", help="filmstrip PNG of an imported clip (.npz from `motion import`) on the body")
    show.add_argument("clip", help="clip .npz with poses (T,72), trans (T,3), fps")
    show.add_argument("-o", "--output", type=output_path, required=True, help="output .png")
    show.add_argument("--frames", type=count(1, 1000), default=8, help="panels per row (default 8)")
    show.add_argument("--body", default="open-smpl", help="body to pose (default open-smpl, mean shape)")
    show.set_defaults(func=_show)
    chk = sub.add_parser("check", help="import every data/cmu trial and report retargeting quality")
    chk.add_argument("--data", default=None, help="data folder (default ../shared/data)")
    chk.add_argument("--fps", type=FRAME_RATE, default=30.0)
    chk.add_argument("--trials", nargs="*", default=None, help="only these trial ids")
    chk.add_argument("--report", default=None, help="write the markdown report here (e.g. docs/motion.md)")
    chk.set_defaults(func=_check)
    parser.set_defaults(func=lambda args: parser.print_help())


def _smpl_joint_names() -> list[str]:
    from h4d.body.joints import SMPL_JOINT_NAMES

    return list(SMPL_JOINT_NAMES)


def _rest_joints(body: str):
    from h4d.body.model import BodyModel

    return BodyModel.load(body).rest_joints().detach().cpu().numpy()[0].astype("float64")


def _import(args: argparse.Namespace) -> int:
    import numpy as np

    from h4d.io import check_output_path, save_npz_atomic
    from h4d.motion.clips import load_clip

    check_output_path(args.output)  # before the import's work
    clip = load_clip(
        args.path,
        args.data,
        fps=args.fps,
        rest_joints=_rest_joints(args.body),
        joint_map=args.joint_map,
        source_fps=args.source_fps,
        reference_frame=args.reference_frame,
        tpose=args.tpose,
        reference=args.reference,
    )
    save_npz_atomic(
        args.output,
        poses=clip.poses,
        trans=clip.trans,
        fps=np.float32(clip.fps),
        trial=np.str_(clip.trial or ""),
        subject=np.str_(clip.subject or ""),
        notes=np.str_("\n".join(clip.notes)),
    )
    print(f"{args.output}: {clip.num_frames} frames at {clip.fps:g} fps ({clip.source})")
    for note in clip.notes:
        if note.startswith("warning:") or "not a T-pose" in note or "rest alignment inferred" in note:
            print(f"h4d motion import: {note}", file=sys.stderr)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from h4d.errors import InputError
    from h4d.io import write_text_atomic
    from h4d.motion.clips import load_clip
    from h4d.motion.compare import compare_poses, format_table

    a = load_clip(args.a, args.data, fps=args.fps, joint_map=args.joint_map_a)
    b = load_clip(args.b, args.data, fps=args.fps, joint_map=args.joint_map_b)
    if args.offset >= b.num_frames:
        raise InputError(
            f"--offset {args.offset} skips all of b's {b.num_frames} frames (at {args.fps:g} fps)", b.source
        )
    rows = compare_poses(a.poses, b.poses[args.offset :])
    print(
        f"{a.source} ({a.num_frames} frames) vs {b.source} ({b.num_frames} frames, from frame {args.offset}) "
        f"at {args.fps:g} fps"
    )
    print(format_table(rows))
    if args.json:
        import json

        write_text_atomic(args.json, json.dumps(rows, indent=1) + "\n")
    return 0


def _show(args: argparse.Namespace) -> int:
    from h4d.body.model import BodyModel
    from h4d.viz.clip import clip_filmstrip

    path = clip_filmstrip(args.clip, args.output, BodyModel.load(args.body), n_frames=args.frames)
    print(f"wrote {path}")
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
