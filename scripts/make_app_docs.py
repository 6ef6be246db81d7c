"""Regenerate docs/apps/: one page per application with the exact commands and the pictures
they produce, on real scans written from the CMU-Open4D evaluation windows.

    python scripts/make_app_docs.py --data out/open4d [--checkpoint FILE (default: the shipped model)]

Writes the scans (per-frame PLY point clouds) to out/scans/, runs every application through
the `h4d` command line exactly as the pages show, copies the filmstrips into docs/apps/,
renders the viewer (headless Chromium, when installed) into docs/viewer.png, and writes the
pages. Nothing on the pages is written by hand.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from h4d.cli.main import main as h4d  # noqa: E402
from h4d.data.dataset import Open4DDataset, window_title  # noqa: E402
from h4d import __version__  # noqa: E402
from h4d.io import file_sha256, write_text_atomic  # noqa: E402
from h4d.paths import shipped_checkpoint  # noqa: E402


def write_scans(dataset: Open4DDataset, index: int, folder: Path, frames: range | list | None = None) -> str:
    """Window `index`'s points, with its true translation, as scan_TTTT.ply files."""
    item = dataset[index]
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    points, trans = item["points"].numpy(), item["trans"].numpy()
    for t in frames if frames is not None else range(len(points)):
        trimesh.PointCloud(points[t] + trans[t]).export(folder / f"scan_{t:04d}.ply")
    return window_title(item, dataset.split, index)


def run(command: list[str]) -> str:
    print("$ h4d " + " ".join(command), flush=True)
    if h4d(command) != 0:
        raise SystemExit(f"h4d {' '.join(command)} failed")
    return "h4d " + " ".join(command)


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def page(name: str, title: str, what: str, commands: list[str], picture: Path, notes: list[str]) -> str:
    lines = [f"# {title}", "", what, "", "```bash", *commands, "```", "", f"![{name}]({picture.name})", ""]
    lines += [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def screenshot(viewer: Path, target: Path) -> bool:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        return False
    subprocess.run(
        [
            browser,
            "--headless=new",
            "--no-sandbox",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--window-size=1000,620",
            "--virtual-time-budget=4000",
            f"--screenshot={target}",
            viewer.resolve().as_uri() + "#frame=12&yaw=20",
        ],
        capture_output=True,
        timeout=120,
    )
    return target.is_file()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("out/open4d"))
    ap.add_argument("--checkpoint", type=Path, default=shipped_checkpoint())
    ap.add_argument("--work", type=Path, default=Path("out"))
    ap.add_argument("--docs", type=Path, default=ROOT / "docs" / "apps")
    args = ap.parse_args()
    test = Open4DDataset(args.data, "test", n_points=None)
    other = Open4DDataset(args.data, "test_id", n_points=None)
    scans, apps, docs = args.work / "scans", args.work / "apps", args.docs
    docs.mkdir(parents=True, exist_ok=True)
    shipped = shipped_checkpoint().resolve()
    ckpt = [] if args.checkpoint.resolve() == shipped else ["--checkpoint", str(args.checkpoint)]
    pages = {}

    title = write_scans(test, 0, scans / "test0")
    cmd = run(["reconstruct", str(scans / "test0"), "-o", str(apps / "reconstruct"), *ckpt])
    s = summary(apps / "reconstruct")
    pages["reconstruct"] = (
        "4D reconstruction",
        "A folder of per-frame scans (any format, any number of points) in, clothed and naked mesh "
        "sequences out, feed-forward: each 30-frame window is encoded into H4D's codes and decoded.",
        [
            cmd,
            f"h4d export {apps / 'reconstruct'} --format glb -o {apps / 'reconstruct' / 'glb'}",
            f"h4d view {apps / 'reconstruct'} {scans / 'test0'}",
        ],
        apps / "reconstruct",
        [f"input: {title} written as {s.get('frames', 30)} PLY scans"],
    )
    run(["export", str(apps / "reconstruct"), "--format", "glb", "-o", str(apps / "reconstruct" / "glb")])

    identity = write_scans(other, 0, scans / "identity")
    cmd = run(["retarget", str(scans / "identity"), str(scans / "test0"), "-o", str(apps / "retarget"), *ckpt])
    pages["retarget"] = (
        "Motion retargeting",
        "The person of one sequence moving as another: the identity's shape and clothing codes, the "
        "motion's pose and motion codes (the paper's code swap).",
        [cmd],
        apps / "retarget",
        [f"identity: {identity}; motion: {title}"],
    )

    cmd = run(["fit", str(scans / "test0"), "-o", str(apps / "fit"), "--protocol", "fast", *ckpt])
    pages["fit"] = (
        "Fitting (auto-decoding)",
        "The codes optimised against the scans with the decoder frozen: Chamfer to points sampled on the "
        "decoded mesh, shape and pose priors. `--protocol reference` is the paper's (much slower on a CPU).",
        [cmd],
        apps / "fit",
        [f"input: {title}"],
    )

    write_scans(test, 0, scans / "gaps", frames=[t for t in range(30) if t % 3 == 0 or t > 24])
    cmd = run(["complete", str(scans / "gaps"), "--frames", "30", "-o", str(apps / "complete"), *ckpt])
    pages["complete"] = (
        "Temporal completion",
        "Frames missing from a numbered sequence (the last number in a file name is its frame) are "
        "filled by fitting the codes to the frames that are there and decoding all of them.",
        [cmd],
        apps / "complete",
        [f"input: {title}, frames 0, 3, 6, ..., 24 and 25-29 only"],
    )

    write_scans(test, 0, scans / "first20", frames=range(20))
    cmd = run(["predict", str(scans / "first20"), "--future", "10", "-o", str(apps / "predict"), *ckpt])
    pages["predict"] = (
        "Future prediction",
        "The frames after the given ones: the codes fitted to frames 0-19, frames 20-29 decoded.",
        [cmd],
        apps / "predict",
        [f"input: {title}, frames 0-19"],
    )

    which = f"the checkpoint shipped in h4d {__version__}" if not ckpt else f"`{args.checkpoint.name}`"
    model_line = f"{which} (sha256 {file_sha256(args.checkpoint)[:12]})"
    index = [
        "# Applications",
        "",
        "Each page was produced by `python scripts/make_app_docs.py --data out/open4d` "
        f"with {model_line} on real CMU-Open4D scans (the `test` split's first window written as "
        "PLY point clouds); the commands are the ones it ran.",
        "",
    ]
    for name, (heading, what, commands, out, notes) in pages.items():
        picture = docs / f"{name}.png"
        shutil.copyfile(out / "filmstrip.png", picture)
        s = summary(out)
        notes = notes + [
            f"summary: {', '.join(f'{k} {v}' for k, v in s.items() if isinstance(v, (int, float, str)) and k != 'checkpoint')}"
        ]
        write_text_atomic(docs / f"{name}.md", page(name, heading, what, commands, picture, notes))
        index.append(f"- [{heading}]({name}.md)")
    run(["view", str(apps / "reconstruct"), str(scans / "test0"), "-o", str(apps / "view" / "view.html"), "--no-open"])
    if screenshot(apps / "view" / "view.html", ROOT / "docs" / "viewer.png"):
        index += [
            "",
            "The viewer (`h4d view out/apps/reconstruct out/scans/test0`, headless Chromium screenshot):",
            "",
            "![viewer](../viewer.png)",
        ]
    write_text_atomic(docs / "README.md", "\n".join(index) + "\n")
    print(f"wrote {docs}")


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
