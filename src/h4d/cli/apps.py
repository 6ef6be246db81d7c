"""The applications on a user's folder of per-frame point clouds or meshes
(h4d.data.user_frames): `h4d reconstruct`, `retarget`, `fit`, `complete`, `predict`.

Each writes into its -o folder: result.npz (world-space clothed / naked vertices, keypoints,
poses, betas, translation, faces, the observation mask and every window's codes),
meshes/clothed_TTTT.obj and naked_TTTT.obj per frame, filmstrip.png and summary.json.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from h4d.cli.checks import SEED, box, count, output_path


def _common(p: argparse.ArgumentParser, folder_help: str = "folder of per-frame .ply/.obj/.npy/.npz files") -> None:
    p.add_argument("folder", type=Path, help=folder_help)
    p.add_argument("-o", "--out", type=output_path, required=True, help="output folder")
    p.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        help="trained model (default: the shipped model, h4d.paths.shipped_checkpoint())",
    )
    p.add_argument(
        "--points-per-mesh",
        type=count(1, 10_000_000),
        default=8192,
        help="points sampled on each input mesh (default 8192)",
    )
    p.add_argument(
        "--overlap",
        type=count(0, 29),
        default=10,
        help="frames shared by consecutive 30-frame windows of a longer sequence (default 10)",
    )
    p.add_argument("--no-meshes", action="store_true", help="do not write per-frame OBJ meshes")
    p.add_argument("--seed", type=SEED, default=0)


DEPTH_HELP = (
    "FOLDER is a depth recording: depth images (.npy, metres) with cameras.json, or a capture of several "
    "depth cameras (`h4d data captures` layout: the room is removed first, what was kept goes to "
    "OUT/segmentation/)"
)


def _capture_options(p: argparse.ArgumentParser, depth_help: str) -> None:
    """--depth (`depth_help` says what the command does with the recording), --one-sided, --bbox, --background."""
    p.add_argument("--depth", action="store_true", help=f"{DEPTH_HELP}; {depth_help}")
    p.add_argument(
        "--one-sided",
        action="store_true",
        help="the point files are one side of the person (what one or a few depth cameras see): read by "
        "the model's estimator for one-sided input, and treated as partial points (as --depth input is)",
    )
    p.add_argument(
        "--bbox",
        type=box,
        default=None,
        help="with --depth on a capture: keep only the person reaching into this box "
        "'xmin,ymin,zmin,xmax,ymax,zmax' (metres, the capture's world frame)",
    )
    p.add_argument(
        "--background",
        type=Path,
        default=None,
        help="with --depth on a capture: a capture of the same cameras without the person, removed first",
    )


def _fitting(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument(
        "--protocol",
        choices=("reference", "fast"),
        default=default,
        help="auto-decoding: the reference (500 iterations, Adam 3e-2, random N(0, 0.01) codes unless "
        "--init encoder; ~13 min per window on one CPU core here, BENCHMARKS.md) or the fast variant (encoder init, 30 coarse "
        f"LMM-body iterations, then 10 of the full decoder on 4 frames per step; ~6 s; default {default})",
    )
    p.add_argument(
        "--init",
        choices=("encoder", "random"),
        default=None,
        help="initial codes (default: random for the reference protocol, encoder for fast)",
    )
    p.add_argument(
        "--iterations",
        type=count(1, 1_000_000),
        default=None,
        help="override the protocol's iteration count (the fast variant's 30 coarse ones stay)",
    )
    p.add_argument(
        "--init-per-frame",
        action="store_true",
        help="start from the per-frame body fit projected onto the LMM instead (slower; better when the "
        "encoder's pose is far off, worse when the per-frame fit flips a frame)",
    )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reconstruct",
        help="point-cloud sequence -> clothed and naked mesh sequences (feed-forward)",
        description="Feed-forward H4D on any number of frames (overlapping 30-frame windows "
        "cross-faded at the seams) and points per frame; each frame is centred by the mean of its "
        "points and the translation recovered by matching the decoded surface's centroid. "
        "--refine adds auto-decoding.",
    )
    _common(p)
    p.add_argument(
        "--refine",
        choices=("none", "fast", "reference"),
        default="none",
        help="refine the feed-forward codes by fitting (default none)",
    )
    _capture_options(p, "partial points: the observed-to-surface data term when refining")
    p.set_defaults(func=_reconstruct)

    p = subparsers.add_parser(
        "retarget",
        help="identity sequence + motion sequence -> the identity moving with the motion",
        description="Codes swapped as in the paper: the identity's c_s and c_a (Shape-Comp), the "
        "motion's c_p, c_m and c_a (LMM, Motion-Comp). The identity's first 30 frames are used; "
        "the motion may have any length.",
    )
    _common(p, "identity: folder of per-frame files")
    p.add_argument("motion", type=Path, help="motion: folder of per-frame files")
    p.set_defaults(func=_retarget)

    p = subparsers.add_parser(
        "fit",
        help="auto-decoding: the codes optimised against the frames, decoder frozen",
        description="Bidirectional Chamfer between points sampled on the decoded clothed mesh and "
        "each observed frame, shape prior and Gaussian pose prior with the reference schedule.",
    )
    _common(p)
    _fitting(p, "reference")
    p.add_argument(
        "--observed",
        default=None,
        help="frames to fit, e.g. '0-9,15,20-29' (default all; the others are decoded, not looked at)",
    )
    _capture_options(p, "fitted with the one-directional observed-point-to-surface term (spatial completion)")
    p.set_defaults(func=_fit)

    p = subparsers.add_parser(
        "complete",
        help="temporal completion: fill the frames missing from a numbered sequence",
        description="File names carry the frame index (the last number in the name: "
        "scan_0007.ply is frame 7); frames with no file are completed by fitting.",
    )
    _common(p)
    _fitting(p, "fast")
    p.add_argument(
        "--frames", type=count(1, 1_000_000), default=None, help="sequence length (default: the largest index + 1)"
    )
    _capture_options(
        p,
        "its frames in order; those where no person is found (or no pixel measured) and those past its end "
        "up to --frames are completed",
    )
    p.set_defaults(func=_complete)

    p = subparsers.add_parser(
        "predict",
        help="future prediction: the frames after the given ones",
        description="Fits the observed frames (at most 29) and decodes the following ones of the same 30-frame window.",
    )
    _common(p)
    _fitting(p, "fast")
    p.add_argument(
        "--future", type=count(1, 100_000), default=10, help="frames to predict after the last given one (default 10)"
    )
    _capture_options(p, "its frames are the given ones")
    p.set_defaults(func=_predict)


# ---------------------------------------------------------------------------- handlers
def _load(args):
    import torch

    from h4d.api import load_model
    from h4d.errors import InputError

    torch.set_num_threads(1)
    if args.out.exists() and not args.out.is_dir():
        raise InputError("-o must be a folder", args.out)
    if not getattr(args, "depth", False) and (getattr(args, "bbox", None) or getattr(args, "background", None)):
        raise InputError("--bbox and --background need --depth (they apply to a capture folder)")
    model = load_model(args.checkpoint)
    args.checkpoint = model.checkpoint  # the file used, for summary.json
    return model.network, model.stage, model.n_points


def _frames(folder: Path, args):
    """The folder's frames; one that cannot be a person is None (missing) with a warning."""
    from h4d.api import load_frames

    return load_frames(folder, args.points_per_mesh, args.seed)


def _fit_config(args):
    from dataclasses import replace

    from h4d.api import refine_config

    config = refine_config(args.protocol)
    if args.iterations is not None:
        config = replace(config, iterations=args.iterations)
    init = "per-frame" if args.init_per_frame else args.init or ("encoder" if args.protocol == "fast" else "random")
    return config, init


def _write(args, rec, frames, names, command: str, extra: dict | None = None) -> int:
    import numpy as np

    from h4d.io import write_json_atomic
    from h4d.viz.export import export_mesh
    from h4d.viz.sequence import sequence_filmstrip

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    rec.save(out / "result.npz")
    if not args.no_meshes:
        from tqdm import tqdm

        for t in tqdm(range(rec.num_frames), desc="meshes", unit="frame", disable=rec.num_frames < 30, leave=False):
            export_mesh(out / "meshes" / f"clothed_{t:04d}.obj", rec.vertices_clothed[t], rec.faces)
            export_mesh(out / "meshes" / f"naked_{t:04d}.obj", rec.vertices_naked[t], rec.faces)
    png = sequence_filmstrip(
        frames,
        rec.vertices_clothed,
        rec.vertices_naked,
        rec.faces,
        rec.poses[0, :3],
        out / "filmstrip.png",
        title=f"h4d {command}: {args.folder.name}",
    )
    fits = [w.fit for w in rec.windows if w.fit is not None]
    summary = {
        "command": command,
        "input": str(args.folder),
        "checkpoint": str(args.checkpoint),
        "frames": rec.num_frames,
        "observed_frames": int(rec.observed.sum()),
        "windows": [w.start for w in rec.windows],
        "files": names,
        "translation_first_m": np.round(rec.translation[0], 4).tolist(),
        "fit_seconds": round(sum(f.seconds for f in fits), 1),
        "fit_iterations": [f.iterations for f in fits],
        **(extra or {}),
    }
    write_json_atomic(out / "summary.json", summary)
    print(
        f"h4d {command}: {rec.num_frames} frames ({int(rec.observed.sum())} observed, {len(rec.windows)} window(s)) "
        f"-> {out / 'result.npz'}, {png}" + ("" if args.no_meshes else f", meshes in {out / 'meshes'}")
    )
    return 0


def _reconstruct(args: argparse.Namespace) -> int:
    from h4d.api import refine_config
    from h4d.apps.reconstruct import reconstruct

    model, stage, n_points = _load(args)
    frames, names, segmentation, viewpoints = _input_frames(args)
    refine = refine_config(args.refine)
    rec = reconstruct(
        model,
        frames,
        stage=stage,
        refine=refine,
        partial=args.depth or args.one_sided,
        overlap=args.overlap,
        n_points=n_points,
        seed=args.seed,
        viewpoints=viewpoints,
    )
    return _write(args, rec, frames, names, "reconstruct", _input_summary(args, frames, segmentation))


def _retarget(args: argparse.Namespace) -> int:
    from h4d.apps.retarget import retarget

    model, stage, n_points = _load(args)
    identity, _ = _frames(args.folder, args)
    motion, names = _frames(args.motion, args)
    rec = retarget(model, identity, motion, overlap=args.overlap, n_points=n_points, seed=args.seed)
    return _write(args, rec, motion, names, "retarget", {"motion": str(args.motion)})


def parse_frames(text: str, count: int) -> list[int]:
    """'0-9,15' -> [0, ..., 9, 15], each in [0, count)."""
    from h4d.errors import InputError

    chosen = set()
    for part in text.split(","):
        part = part.strip()
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not match:
            raise InputError(f"--observed: cannot read '{part}' (use e.g. 0-9,15)")
        first, last = int(match.group(1)), int(match.group(2) or match.group(1))
        if first > last or last >= count:
            raise InputError(f"--observed: '{part}' is outside frames 0..{count - 1}")
        chosen.update(range(first, last + 1))
    return sorted(chosen)


def _fit(args: argparse.Namespace) -> int:
    import numpy as np

    from h4d.apps.reconstruct import reconstruct

    model, stage, n_points = _load(args)
    frames, names, segmentation, viewpoints = _input_frames(args)
    observed = np.ones(len(frames), bool)
    if args.observed:
        observed[:] = False
        observed[parse_frames(args.observed, len(frames))] = True
    config, init = _fit_config(args)
    rec = reconstruct(
        model,
        frames,
        observed=observed,
        stage=stage,
        refine=config,
        partial=args.depth or args.one_sided,
        overlap=args.overlap,
        n_points=n_points,
        seed=args.seed,
        init=init,
        viewpoints=viewpoints,
    )
    extra = _input_summary(args, frames, segmentation)
    return _write(args, rec, [f if o else None for f, o in zip(frames, observed)], names, "fit", extra)


def _input_frames(args, missing_ok: bool = False):
    """FOLDER's frames, their names, for a capture the Segmentation that found the person, and
    for --depth every frame's camera positions (T, C, 3; None for point files): point files,
    or with --depth a depth recording."""
    if args.depth:
        frames, names, segmentation, viewpoints = _depth_frames(args, missing_ok)
        return list(frames), names, segmentation, viewpoints
    return (*_frames(args.folder, args), None, None)


def _input_summary(args, frames, segmentation) -> dict:
    """summary.json's record of the input (and OUT/segmentation/ for a capture)."""
    extra = {"input_kind": "depth" if args.depth else "points"}
    if segmentation is not None:
        extra["segmentation"] = _write_segmentation(args.out, frames, segmentation)
    return extra


def _depth_frames(args, missing_ok: bool = False):
    """--depth input: a capture of several cameras (segmented) or depth images of the person alone.
    `missing_ok`: a frame with no person (or no measured pixel) is None, to be completed."""
    from h4d.data.captures import is_capture
    from h4d.data.plausibility import screen_frames
    from h4d.data.user_frames import load_capture_frames, load_depth_frames
    from h4d.errors import InputError
    from h4d.geometry.segment import SegmentConfig

    folder, segmentation = args.folder, None
    if is_capture(folder):
        config = SegmentConfig(bbox=args.bbox)
        frames, names, segmentation, viewpoints = load_capture_frames(
            folder, config, background=args.background, missing_ok=missing_ok, with_viewpoints=True
        )
    else:
        if args.bbox is not None or args.background is not None:
            raise InputError("--bbox and --background apply to a capture folder (cameras.json of h4d-capture)", folder)
        frames, names, viewpoints = load_depth_frames(folder, missing_ok=missing_ok, with_viewpoints=True)
    return screen_frames(frames, names, folder), names, segmentation, viewpoints


def _write_segmentation(out, frames, segmentation) -> dict:
    """What the room removal kept, per frame (OUT/segmentation/*.ply), and its summary."""
    from h4d.viz.export import export_points

    for name, points in zip(segmentation_names(len(frames)), frames):
        if points is not None:  # a frame with no person in it (missing) has no file
            export_points(out / "segmentation" / name, points)
    summary = dict(segmentation.stats)
    summary["up"] = None if segmentation.up is None else [float(v) for v in segmentation.up]
    summary["planes"] = [
        {"normal": [float(v) for v in p.normal], "offset": float(p.offset), "inliers": p.inliers}
        for p in segmentation.planes
    ]
    return summary


def segmentation_names(count: int) -> list[str]:
    return [f"person_{t:04d}.ply" for t in range(count)]


def frame_indices(names: list[str]) -> list[int]:
    """The last number in each file name: its frame index."""
    from h4d.errors import InputError

    indices = []
    for name in names:
        numbers = re.findall(r"\d+", Path(name).stem)
        if not numbers:
            raise InputError(f"'{name}' has no frame number in its name (e.g. scan_0007.ply)")
        indices.append(int(numbers[-1]))
    if len(set(indices)) != len(indices):
        raise InputError(f"two files share a frame number: {sorted(indices)}")
    return indices


def _numbered(args, length: int | None):
    frames, names = _frames(args.folder, args)
    return _placed(frames, names, length), names


def _placed(frames, names: list[str], length: int | None) -> list:
    """Frames at the index their file name carries (the last number; the first file's is frame
    0), None where no file is: a sequence of `length` (default: up to the last file)."""
    from h4d.errors import InputError

    indices = frame_indices(names)
    first = min(indices)
    length = length if length is not None else max(indices) - first + 1
    if max(indices) - first >= length:
        raise InputError(f"frame numbers span {max(indices) - first + 1} frames, more than --frames {length}")
    sequence = [None] * length
    for index, points in zip(indices, frames):
        sequence[index - first] = points
    return sequence


def _complete(args: argparse.Namespace) -> int:
    from h4d.apps.reconstruct import reconstruct
    from h4d.errors import InputError

    model, stage, n_points = _load(args)
    segmentation, viewpoints = None, None
    if args.depth:
        # a recording's frames in order; those where nobody was found (or no pixel measured),
        # and those past its end up to --frames, are the ones completed
        sequence, names, segmentation, viewpoints = _input_frames(args, missing_ok=True)
        if segmentation is None:  # depth images: a frame number missing from the names is a gap
            sequence = _placed(sequence, names, args.frames)
            viewpoints = _placed(list(viewpoints), names, args.frames)  # gaps: None, as the frames
        elif args.frames is not None:
            if args.frames < len(sequence):
                raise InputError(f"--frames {args.frames} is shorter than the recording ({len(sequence)} frames)")
            viewpoints = list(viewpoints) + [None] * (args.frames - len(sequence))  # reconstruct fills them
            sequence += [None] * (args.frames - len(sequence))
        if all(f is not None for f in sequence):
            print("h4d: note: every frame of the recording holds the person; nothing to complete", file=sys.stderr)
    else:
        sequence, names = _numbered(args, args.frames)
    config, init = _fit_config(args)
    rec = reconstruct(
        model,
        sequence,
        stage=stage,
        refine=config,
        partial=args.depth or args.one_sided,
        overlap=args.overlap,
        n_points=n_points,
        seed=args.seed,
        init=init,
        viewpoints=viewpoints,
    )
    return _write(args, rec, sequence, names, "complete", _input_summary(args, sequence, segmentation))


def _predict(args: argparse.Namespace) -> int:
    from h4d.apps.reconstruct import reconstruct
    from h4d.errors import InputError

    model, stage, n_points = _load(args)
    if args.depth:
        sequence, names, segmentation, viewpoints = _input_frames(args)
    else:
        (sequence, names), segmentation, viewpoints = _numbered(args, None), None, None
    window = model.config.num_frames
    if len(sequence) + args.future > window:  # (--future >= 1: the parser's range)
        raise InputError(f"{len(sequence)} given + {args.future} future frames must fit one {window}-frame window")
    sequence = sequence + [None] * args.future
    if viewpoints is not None:  # the future frames take the last recorded frame's cameras (reconstruct)
        viewpoints = list(viewpoints) + [None] * args.future
    config, init = _fit_config(args)
    rec = reconstruct(
        model,
        sequence,
        stage=stage,
        refine=config,
        partial=args.depth or args.one_sided,
        n_points=n_points,
        seed=args.seed,
        init=init,
        viewpoints=viewpoints,
    )
    extra = _input_summary(args, sequence[: len(names)], segmentation)
    return _write(args, rec, sequence, names, "predict", extra)
