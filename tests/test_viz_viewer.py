"""The viewer page in headless Chromium (Debian's package; scripts/browser.sh installs it):
it loads without console errors, draws the body, the frame slider changes the picture and
a layer toggle hides its layer."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from h4d.errors import InputError
from h4d.viz.viewer import Layer, Sequence, write_viewer

BACKGROUND = np.array([0xF4, 0xF4, 0xF2]) / 255.0


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("CI is set but chromium is missing (scripts/browser.sh installs Debian's package)")
        pytest.skip("no chromium (scripts/browser.sh installs Debian's package)")
    return found


def moving_scene(frames: int = 30):
    """A capsule 'body' walking across and turning, and a point cloud beside it."""
    mesh = trimesh.creation.capsule(height=1.2, radius=0.25, count=[16, 16])
    t = np.linspace(0, 1, frames)
    vertices = np.stack(
        [
            mesh.vertices @ trimesh.transformations.rotation_matrix(a, [0, 0, 1])[:3, :3].T + [1.2 * (s - 0.5), 0.9, 0]
            for a, s in zip(np.linspace(0, 1.4, frames), t)
        ]
    )
    rng = np.random.default_rng(0)
    points = [rng.normal(size=(300 + 10 * i, 3)) * 0.2 + [0, 0.9, 0] for i in range(frames)]
    errors = np.abs(vertices[..., 0] - vertices[:, :1, 0])
    return [
        Sequence("moving", [Layer("clothed", "mesh", vertices, mesh.faces, errors=errors)]),
        Sequence("scan", [Layer("points", "points", points)]),
    ]


def screenshot(page, fragment: str, tmp_path, name: str) -> tuple[np.ndarray, str]:
    import matplotlib.image as mpimg

    png = tmp_path / f"{name}.png"
    cmd = [
        chromium(),
        "--headless=new",
        "--no-sandbox",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--window-size=800,600",
        "--virtual-time-budget=4000",
        "--enable-logging=stderr",
        "--v=0",
        f"--screenshot={png}",
        page.resolve().as_uri() + "#" + fragment,
    ]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert png.is_file(), run.stderr[-2000:]
    return mpimg.imread(png)[..., :3], run.stderr


def drawn(image: np.ndarray) -> np.ndarray:
    """Pixels of the 3D view (bar and titles cut off) that are neither background nor grid."""
    view = image[40:-60]
    return np.abs(view - BACKGROUND).max(axis=-1) > 0.12


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    return write_viewer(tmp_path_factory.mktemp("viewer") / "view.html", moving_scene())


def test_the_page_loads_draws_and_responds_to_its_controls(page, tmp_path):
    first, log = screenshot(page, "frame=0", tmp_path, "first")
    console = [line for line in log.splitlines() if ":CONSOLE" in line]
    assert console == [], console
    region = drawn(first)
    assert region.mean() > 0.01, "nothing drawn"
    later, _ = screenshot(page, "frame=25", tmp_path, "later")
    assert np.mean(np.abs(later - first).max(axis=-1) > 0.1) > 0.005, "the frame slider did not change the picture"
    hidden, _ = screenshot(page, "frame=0&hide=0.clothed", tmp_path, "hidden")
    # the capsule's colour is gone, the points stay
    capsule = np.abs(first[40:-60] - np.array([0xC9, 0xA2, 0x7E]) / 255.0).max(axis=-1) < 0.25
    capsule_after = np.abs(hidden[40:-60] - np.array([0xC9, 0xA2, 0x7E]) / 255.0).max(axis=-1) < 0.25
    assert capsule.mean() > 0.005 and capsule_after.mean() < 0.1 * capsule.mean()
    assert drawn(hidden).mean() > 0.001  # the point cloud is still there
    coloured, _ = screenshot(page, "frame=0&errors=1", tmp_path, "errors")
    assert np.mean(np.abs(coloured - first).max(axis=-1) > 0.1) > 0.005, "error colours changed nothing"


def test_bad_layers_are_clear_errors(tmp_path):
    with pytest.raises(InputError, match="frame counts"):
        write_viewer(
            tmp_path / "v.html",
            [
                Sequence(
                    "x",
                    [
                        Layer("points", "points", [np.zeros((3, 3))] * 2),
                        Layer("points2", "points", [np.zeros((3, 3))] * 3),
                    ],
                )
            ],
        )
    with pytest.raises(InputError, match="faces"):
        write_viewer(
            tmp_path / "v.html", [Sequence("x", [Layer("m", "mesh", np.zeros((2, 3, 3)), np.array([[0, 1, 5]]))])]
        )
    with pytest.raises(InputError, match="NaN"):
        write_viewer(tmp_path / "v.html", [Sequence("x", [Layer("p", "points", [np.full((3, 3), np.nan)])])])
    with pytest.raises(InputError, match="nothing to show"):
        write_viewer(tmp_path / "v.html", [])
    assert list(tmp_path.iterdir()) == []  # none of the refused pages wrote anything


def test_a_page_path_that_cannot_be_written_writes_nothing(tmp_path):
    seq = [Sequence("x", [Layer("p", "points", [np.zeros((3, 3))])])]
    (tmp_path / "folder").mkdir()
    (tmp_path / "a_file").write_text("x")
    for bad, message in (
        (tmp_path / "folder", "is a folder"),
        (tmp_path / "page.txt", "ending in .html"),
        (tmp_path / "a_file" / "v.html", "is a file"),
        (tmp_path / "a_file" / "deeper" / "v.html", "is a file"),
    ):
        with pytest.raises(InputError, match=message):
            write_viewer(bad, seq)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a_file", "folder"]  # no three.js, no data file
    write_viewer(tmp_path / "new" / "deeper" / "v.html", seq)  # missing folders are made
    assert sorted(p.name for p in (tmp_path / "new" / "deeper").iterdir()) == ["three.js", "v.data.js", "v.html"]


def test_view_command_takes_results_scans_and_clips(tmp_path, capsys):
    from h4d.cli.main import main

    mesh = trimesh.creation.icosphere(subdivisions=2)
    frames = np.stack([mesh.vertices + [0.1 * t, 0, 0] for t in range(4)])
    result = tmp_path / "recon"
    result.mkdir()
    np.savez(result / "result.npz", vertices_clothed=frames, vertices_naked=frames * 0.9, faces=mesh.faces)
    scans = tmp_path / "scans"
    scans.mkdir()
    for t in range(4):
        trimesh.Trimesh(frames[t], mesh.faces).export(scans / f"frame_{t:02d}.ply")
    clip = tmp_path / "clip.npz"
    np.savez(clip, poses=np.zeros((5, 72)), trans=np.zeros((5, 3)), fps=np.float32(30))
    page = tmp_path / "out" / "view.html"
    assert main(["view", str(result), str(scans), "-o", str(page), "--no-open"]) == 0
    data = (tmp_path / "out" / "view.data.js").read_text()
    assert '"title":"recon"' in data and '"title":"scans"' in data
    assert main(["view", str(clip), "-o", str(tmp_path / "clip" / "view.html"), "--no-open"]) == 0
    bad = tmp_path / "bad.npz"
    np.savez(bad, something=np.zeros(3))
    assert main(["view", str(bad), "-o", str(page), "--no-open"]) == 2
    assert "not something h4d view shows" in capsys.readouterr().err
    broken = tmp_path / "broken.npz"  # faces beyond the vertices: the error names the input
    np.savez(broken, vertices_clothed=frames[:, :5], faces=mesh.faces)
    assert main(["view", str(result), str(broken), "-o", str(page), "--no-open"]) == 2
    assert "sequence 'broken': mesh layer 'clothed': faces must index the 5 vertices" in capsys.readouterr().err
    for fps in ("0", "nan", "-5"):  # a playback rate that plays nothing
        assert main(["view", str(scans), "--fps", fps, "-o", str(page), "--no-open"]) == 2
        assert "argument --fps: must be in (0, 1000]" in capsys.readouterr().err
