"""`h4d export RESULT --format obj|ply|glb|npz`: a result of `h4d reconstruct / retarget / fit /
complete / predict` (its result.npz) for other tools: per-frame meshes, one animated glTF per
layer (morph targets, h4d.viz.gltf), or the SMPL-format parameters as an AMASS-style .npz
(h4d.viz.amass; Z up, as AMASS)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help="a result's meshes (obj, ply) or SMPL parameters (AMASS-style npz)",
                              description="RESULT is a result.npz (or the folder holding it) written by the "
                              "applications. obj / ply: clothed_TTTT and naked_TTTT meshes per frame into -o; npz: "
                              "poses (T, 156 SMPL-H layout), trans, betas (16), mocap_framerate, gender as AMASS names "
                              "them, Z up, into the -o file; glb: clothed.glb and naked.glb, each one animated glTF 2.0 (morph targets, "
                              "exact vertices) into -o.")
    p.add_argument("result", type=Path, help="result.npz, or the output folder of an application")
    p.add_argument("--format", choices=("obj", "ply", "glb", "npz"), required=True)
    p.add_argument("-o", "--out", type=Path, required=True, help="folder (obj, ply) or .npz file (npz)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate written as mocap_framerate (default 30)")
    p.add_argument("--body", default="open-smpl", help="the body the result was decoded with (its rest pelvis turns "
                   "the translation into AMASS's Z-up frame; default open-smpl)")
    p.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    import numpy as np

    from h4d.errors import InputError
    from h4d.io import load_npz

    path = args.result / "result.npz" if args.result.is_dir() else args.result
    keys = ("vertices_clothed", "vertices_naked", "faces", "poses", "betas", "translation")
    result = load_npz(path, "h4d result", keys, missing_hint="give the result.npz an h4d application wrote")
    if args.format == "npz":
        import torch

        from h4d.body.model import BodyModel
        from h4d.viz.amass import write_amass_npz

        if args.out.suffix != ".npz" or args.out.is_dir():
            raise InputError("--format npz writes one .npz file: give -o FILE.npz", args.out)
        betas = np.asarray(result["betas"], np.float64).mean(0)
        with torch.no_grad():
            pelvis = BodyModel.load(args.body).rest_joints(torch.as_tensor(betas, dtype=torch.float32)[None])[0, 0].numpy()
        written = write_amass_npz(args.out, result["poses"], result["translation"], betas, args.fps, pelvis)
        print(f"h4d export: {len(result['poses'])} frames of SMPL parameters (AMASS layout, Z up) -> {written}")
        return 0
    from h4d.viz.export import export_mesh

    if args.format == "glb":
        from h4d.viz.gltf import write_glb_sequence

        if args.out.exists() and not args.out.is_dir():
            raise InputError("--format glb writes clothed.glb and naked.glb into a folder: -o must be a folder", args.out)
        for layer in ("clothed", "naked"):
            write_glb_sequence(args.out / f"{layer}.glb", result[f"vertices_{layer}"], result["faces"], args.fps)
        print(f"h4d export: {len(result['vertices_clothed'])} frames as animated glTF -> {args.out}/clothed.glb, naked.glb")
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
