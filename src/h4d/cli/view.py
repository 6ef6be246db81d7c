"""`h4d view INPUT...`: one or more sequences in the browser (h4d.viz.viewer): an application's
result (result.npz or its folder), a folder of per-frame scans (.ply/.obj/.off/.stl/.glb/.npy/
.npz), an imported motion clip (.npz from `h4d motion import`) on the body, or a window of a
dataset folder (`h4d data build`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from h4d.cli.checks import FRAME_RATE, count, output_path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help="look at results, scans or motion clips in 3D (a static page, opens offline)",
        description="Writes a viewer page (three.js, bundled: no network) for the inputs side by side and opens it "
        "in the default browser. Each INPUT is an application's result.npz (or its folder), a folder of per-frame "
        "scans, a motion clip .npz from `h4d motion import`, or a dataset folder (--split, --window). Over SSH: --no-open, then copy the folder or serve "
        "it (python -m http.server) through a forwarded port.",
    )
    p.add_argument("inputs", nargs="+", type=Path, help="result.npz / result folder / scan folder / clip .npz")
    p.add_argument(
        "-o",
        "--out",
        type=output_path,
        default=Path("out/view/view.html"),
        help="page to write (default out/view/view.html)",
    )
    p.add_argument("--no-open", action="store_true", help="only write the page")
    p.add_argument("--body", default="open-smpl", help="body a motion clip is shown on (default open-smpl, mean shape)")
    p.add_argument("--fps", type=FRAME_RATE, default=30.0, help="playback rate of scan folders (default 30)")
    p.add_argument("--split", default="test", help="for a dataset folder (`h4d data build`): its split (default test)")
    p.add_argument("--window", type=count(0), default=0, help="for a dataset folder: the window (default 0)")
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from h4d.viz.viewer import check_page_path, write_viewer

    check_page_path(args.out)  # before the inputs are read
    sequences = [_sequence(path, args) for path in args.inputs]
    page = write_viewer(args.out, sequences, title=" | ".join(s.title for s in sequences))
    print(f"h4d view: {len(sequences)} sequence(s) -> {page}")
    if not args.no_open:
        import webbrowser

        webbrowser.open(page.resolve().as_uri())
    return 0


def _sequence(path: Path, args):

    from h4d.errors import InputError
    from h4d.io import load_npz
    from h4d.viz.viewer import Layer, Sequence

    if path.is_dir() and (path / "result.npz").is_file():
        path = path / "result.npz"
    if path.is_dir() and (path / "manifest.json").is_file():
        from h4d.data.dataset import Open4DDataset, window_item, window_title

        dataset = Open4DDataset(path, args.split, n_points=None)
        if not 0 <= args.window < len(dataset):
            raise InputError(
                f"--window {args.window} is outside the {len(dataset)} windows of split {args.split!r}", path
            )
        item = window_item(dataset, args.window)
        faces = dataset.body.faces.numpy()
        layers = [
            Layer("points", "points", list(item["points"].numpy())),
            Layer("clothed", "mesh", item["vertices_clothed"].numpy(), faces),
            Layer("naked", "mesh", item["vertices_naked"].numpy(), faces),
        ]
        return Sequence(window_title(item, args.split, args.window), layers)
    if path.is_dir():
        from h4d.data.user_frames import load_frames

        frames, _ = load_frames(path, points_per_mesh=4096)
        return Sequence(path.name, [Layer("points", "points", frames)], args.fps)
    data = load_npz(path, "viewer input", missing_hint="give a result.npz, a folder of scans or a motion clip .npz")
    if "vertices_clothed" in data and "faces" in data:
        layers = [
            Layer(name, "mesh", data[f"vertices_{name}"], data["faces"])
            for name in ("clothed", "naked")
            if f"vertices_{name}" in data
        ]
        return Sequence(path.parent.name if path.name == "result.npz" else path.stem, layers)
    if "poses" in data and "trans" in data:
        from h4d.body.model import BodyModel
        from h4d.viz.clip import load_clip_arrays, pose_clip

        poses, trans, fps = load_clip_arrays(path)
        body = BodyModel.load(args.body)
        vertices = pose_clip(body, poses, trans)
        return Sequence(path.stem, [Layer("body", "mesh", vertices, body.faces.numpy())], fps)
    raise InputError(
        f"not something h4d view shows (keys {', '.join(sorted(data)[:8])}): expected an application "
        "result (vertices_clothed, faces) or a motion clip (poses, trans)",
        path,
    )
