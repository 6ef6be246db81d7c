"""`h4d export RESULT --format obj|ply|glb|npz`: a result of `h4d reconstruct / retarget / fit /
complete / predict` (its result.npz) for other tools: per-frame meshes, one animated glTF per
layer (morph targets, h4d.viz.gltf), or the SMPL-format parameters as an AMASS-style .npz
(h4d.viz.amass; Z up, as AMASS); --skinned glb: an armature with per-frame joint rotations
(h4d.viz.gltf_skinned)."""

from __future__ import annotations

import argparse
from pathlib import Path

from h4d.cli.checks import FRAME_RATE, output_path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="a result's meshes (obj, ply) or SMPL parameters (AMASS-style npz)",
        description="RESULT is a result.npz (or the folder holding it) written by the "
        "applications. obj / ply: clothed_TTTT and naked_TTTT meshes per frame into -o; npz: "
        "poses (T, 156 SMPL-H layout), trans, betas (16), mocap_framerate, gender as AMASS names "
        "them, Z up, into the -o file; glb: clothed.glb and naked.glb, each one animated glTF 2.0 (morph targets, "
        "exact vertices) into -o.",
    )
    p.add_argument("result", type=Path, help="result.npz, or the output folder of an application")
    p.add_argument("--format", choices=("obj", "ply", "glb", "npz"), required=True)
    p.add_argument("-o", "--out", type=output_path, required=True, help="folder (obj, ply) or .npz file (npz)")
    p.add_argument("--fps", type=FRAME_RATE, default=30.0, help="frame rate written as mocap_framerate (default 30)")
    p.add_argument(
        "--skinned",
        action="store_true",
        help="glb: a skinned mesh on the 24-joint skeleton with per-frame joint rotations (an armature "
        "Blender plays), clothing as per-frame morph targets, instead of per-frame vertex morph targets",
    )
    p.add_argument(
        "--body",
        default="open-smpl",
        help="the body the result was decoded with (its rest pelvis turns "
        "the translation into AMASS's Z-up frame; default open-smpl)",
    )
    p.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    import numpy as np

    from h4d.errors import InputError
    from h4d.io import load_npz

    path = args.result / "result.npz" if args.result.is_dir() else args.result
    keys = ("vertices_clothed", "vertices_naked", "faces", "poses", "betas", "translation")
    result = load_npz(path, "h4d result", keys, missing_hint="give the result.npz an h4d application wrote")
    from h4d.viz.export import check_result_arrays

    check_result_arrays(result, path)  # every format: nothing written from a broken result
    if args.format == "npz":
        import torch

        from h4d.body.model import BodyModel
        from h4d.viz.amass import write_amass_npz

        if args.out.suffix != ".npz" or args.out.is_dir():
            raise InputError("--format npz writes one .npz file: give -o FILE.npz", args.out)
        betas = np.asarray(result["betas"], np.float64).mean(0)
        with torch.no_grad():
            pelvis = (
                BodyModel.load(args.body).rest_joints(torch.as_tensor(betas, dtype=torch.float32)[None])[0, 0].numpy()
            )
        written = write_amass_npz(args.out, result["poses"], result["translation"], betas, args.fps, pelvis)
        print(f"h4d export: {len(result['poses'])} frames of SMPL parameters (AMASS layout, Z up) -> {written}")
        return 0
    from h4d.viz.export import export_mesh

    if args.format == "glb":
        from h4d.viz.gltf import write_glb_sequence

        if args.out.exists() and not args.out.is_dir():
            raise InputError(
                "--format glb writes clothed.glb and naked.glb into a folder: -o must be a folder", args.out
            )
        if args.skinned:
            _write_skinned(args, result)
            return 0
        for layer in ("clothed", "naked"):
            write_glb_sequence(args.out / f"{layer}.glb", result[f"vertices_{layer}"], result["faces"], args.fps)
        print(
            f"h4d export: {len(result['vertices_clothed'])} frames as animated glTF -> {args.out}/clothed.glb, naked.glb"
        )
        return 0
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--format {args.format} writes a folder of meshes: -o must be a folder", args.out)
    faces = result["faces"]
    frames = len(result["vertices_clothed"])
    for t in range(frames):
        for layer in ("clothed", "naked"):
            export_mesh(args.out / f"{layer}_{t:04d}.{args.format}", result[f"vertices_{layer}"][t], faces)
    print(f"h4d export: {frames} frames x (clothed, naked) {args.format} meshes -> {args.out}")
    return 0


def _write_skinned(args, result) -> None:
    import numpy as np
    import torch

    from h4d.body.joints import SMPL_JOINT_NAMES
    from h4d.body.lbs import batch_rigid_transform
    from h4d.body.model import BodyModel
    from h4d.body.rotations import axis_angle_to_matrix
    from h4d.errors import InputError
    from h4d.viz.gltf_skinned import rest_space_offsets, write_glb_skinned

    body = BodyModel.load(args.body)
    if np.asarray(result["faces"]).shape != tuple(body.faces.shape):
        raise InputError(
            f"the result's faces do not match body {args.body!r}: give the body it was decoded with (--body)"
        )
    betas = torch.as_tensor(np.asarray(result["betas"], np.float64).mean(0), dtype=torch.float32)[None]
    poses = torch.as_tensor(np.asarray(result["poses"]), dtype=torch.float32)
    with torch.no_grad():
        rest = body.shaped(betas)[0].numpy()
        joints = body.rest_joints(betas)
        rotations = axis_angle_to_matrix(body.full_pose(poses).reshape(len(poses), body.num_joints, 3))
        _, transforms = batch_rigid_transform(rotations, joints.expand(len(poses), -1, -1), body.parents)
    weights = body.weights.numpy()
    offsets = rest_space_offsets(
        np.asarray(result["vertices_clothed"], np.float64) - np.asarray(result["vertices_naked"], np.float64),
        weights,
        transforms.numpy(),
    )
    names = list(SMPL_JOINT_NAMES) if body.num_joints == 24 else None
    common = dict(
        rest_vertices=rest,
        faces=result["faces"],
        weights=weights,
        parents=list(body.parents),
        rest_joints=joints[0].numpy(),
        rotations=rotations.numpy(),
        trans=result["translation"],
        fps=args.fps,
        joint_names=names,
    )
    write_glb_skinned(args.out / "naked_skinned.glb", **common)
    write_glb_skinned(args.out / "clothed_skinned.glb", rest_offsets=offsets, **common)
    print(
        f"h4d export: {len(poses)} frames as skinned glTF ({body.num_joints} joints) -> "
        f"{args.out}/naked_skinned.glb, clothed_skinned.glb"
    )
