"""`h4d reconstruct / retarget / fit / complete / predict` on a user folder, with the shipped
model: outputs written, shapes right, masks from file numbers, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from h4d.cli.main import main
from h4d.paths import shipped_checkpoint

CHECKPOINT = shipped_checkpoint()
pytestmark = pytest.mark.skipif(CHECKPOINT is None, reason="no shipped checkpoint")


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    """12 frames of a walking body as per-frame files: clouds of varying size and meshes."""
    import torch

    from h4d.body.model import BodyModel
    from h4d.viz.export import export_mesh

    body = BodyModel.load("open-smpl")
    poses = torch.zeros(12, 72)
    poses[:, 3 * 1] = 0.4 * torch.sin(torch.arange(12) / 3.0)  # a hip swinging
    poses[:, 3 * 2] = -poses[:, 3 * 1]
    with torch.no_grad():
        out = body(torch.zeros(12, 10), poses, transl=torch.tensor([[2.0, 0.9, -1.0]]).expand(12, 3) + 0.0)
    folder = tmp_path_factory.mktemp("scans")
    rng = np.random.default_rng(0)
    for t in range(12):
        vertices = out.vertices[t].numpy()
        if t % 3 == 0:
            export_mesh(folder / f"scan_{t:03d}.obj", vertices, body.faces.numpy())
        else:
            np.save(folder / f"scan_{t:03d}.npy", vertices[rng.choice(len(vertices), 3000 + 100 * t)])
    return folder


def test_reconstruct_writes_meshes_arrays_and_a_picture(scans, tmp_path, capsys):
    out = tmp_path / "rec"
    assert main(["reconstruct", str(scans), "-o", str(out)]) == 0
    with np.load(out / "result.npz") as r:
        assert r["vertices_clothed"].shape == (12, 6890, 3) and r["translation"].shape == (12, 3)
        # the body was placed at (2, 0.9, -1): the recovered translation is near it
        assert np.abs(r["translation"].mean(0) - [2.0, 0.9, -1.0]).max() < 0.3
    assert len(list((out / "meshes").glob("clothed_*.obj"))) == 12
    assert (out / "filmstrip.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((out / "summary.json").read_text())["frames"] == 12


def test_complete_and_predict_take_masks_from_file_numbers(scans, tmp_path):
    holes = tmp_path / "holes"
    holes.mkdir()
    for f in sorted(scans.iterdir()):
        if f.stem not in ("scan_004", "scan_005"):
            (holes / f.name).write_bytes(f.read_bytes())
    out = tmp_path / "complete"
    assert main(["complete", str(holes), "-o", str(out), "--iterations", "2", "--no-meshes"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 12 and summary["observed_frames"] == 10
    out = tmp_path / "predict"
    assert main(["predict", str(scans), "-o", str(out), "--future", "5", "--iterations", "2", "--no-meshes"]) == 0
    with np.load(out / "result.npz") as r:
        assert r["vertices_naked"].shape[0] == 17 and r["observed"].sum() == 12
    out = tmp_path / "fit"
    assert (
        main(
            [
                "fit",
                str(scans),
                "-o",
                str(out),
                "--protocol",
                "fast",
                "--iterations",
                "2",
                "--observed",
                "0-5",
                "--no-meshes",
            ]
        )
        == 0
    )
    assert json.loads((out / "summary.json").read_text())["observed_frames"] == 6


def test_retarget_takes_shape_from_the_identity_and_motion_from_the_motion(scans, tmp_path):
    import torch

    from h4d.body.model import BodyModel

    body = BodyModel.load("open-smpl")
    betas = torch.zeros(1, 10)
    betas[0, 0] = 2.5  # a clearly different person, standing still
    with torch.no_grad():
        vertices = body(betas, torch.zeros(1, 72)).vertices[0].numpy()
    identity = tmp_path / "identity"
    identity.mkdir()
    rng = np.random.default_rng(1)
    for t in range(12):
        np.save(identity / f"scan_{t:03d}.npy", vertices[rng.choice(len(vertices), 4000)])
    results = {}
    for name, argv in (
        ("identity", ["reconstruct", str(identity)]),
        ("motion", ["reconstruct", str(scans)]),
        ("retarget", ["retarget", str(identity), str(scans)]),
    ):
        assert main(argv + ["-o", str(tmp_path / f"out_{name}"), "--no-meshes"]) == 0
        with np.load(tmp_path / f"out_{name}" / "result.npz") as r:
            results[name] = {k: r[k] for k in ("betas", "poses", "translation", "vertices_naked")}
    ret, ident, motion = results["retarget"], results["identity"], results["motion"]
    assert ret["vertices_naked"].shape == (12, 6890, 3)
    # the shape is the identity's (its first window), the motion and placement the motion's
    np.testing.assert_allclose(ret["betas"], np.repeat(ident["betas"][:1], 12, 0), atol=1e-5)
    np.testing.assert_allclose(ret["poses"], motion["poses"], atol=1e-5)
    np.testing.assert_allclose(ret["translation"], motion["translation"], atol=1e-5)
    assert np.abs(ret["betas"] - motion["betas"]).max() > 0.3  # so the two really differ
    height = lambda v: float(np.ptp(v[0, :, 1]))  # noqa: E731  (same pose, so height follows shape)
    assert abs(height(ret["vertices_naked"]) - height(motion["vertices_naked"])) > 0.01


def test_app_errors(scans, tmp_path, capsys):
    assert main(["predict", str(scans), "-o", str(tmp_path / "p"), "--future", "25"]) == 2
    assert "must fit one" in capsys.readouterr().err
    assert main(["fit", str(scans), "-o", str(tmp_path / "f"), "--observed", "3-99"]) == 2
    assert "outside frames" in capsys.readouterr().err
    assert main(["reconstruct", str(tmp_path / "missing"), "-o", str(tmp_path / "x")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["reconstruct", str(scans), "-o", str(tmp_path / "s"), "--seed", "-1"]) == 2
    err = capsys.readouterr().err
    assert "--seed" in err and "must be in [0, 4294967295]" in err


def test_reconstruct_a_capture_of_a_person_in_a_room(tmp_path, capsys):
    """Two depth cameras in a room: the room is removed, the person reconstructed where it stood."""
    import torch

    from h4d.body.model import BodyModel
    from h4d.data.captures import CaptureConfig, render_window, write_capture

    body = BodyModel.load("open-smpl")
    poses = torch.zeros(8, 72)
    poses[:, 3 * 16 + 2] = -1.2 + 0.1 * torch.arange(8)  # the left arm lowering
    with torch.no_grad():
        out = body(torch.zeros(8, 10), poses)
    world = out.vertices.numpy()
    world = world + np.array([1.0, -world[..., 1].min(), 0.5]) + np.linspace(0, 0.4, 8)[:, None, None] * [1, 0, 0]
    depth, mask, cameras = render_window(world, body.faces.numpy(), CaptureConfig(views=2, size_scale=0.5), seed=3)
    capture = write_capture(tmp_path / "capture", depth, cameras, 30.0, mask)
    result = tmp_path / "rec"
    assert main(["reconstruct", str(capture), "--depth", "-o", str(result), "--no-meshes"]) == 0
    summary = json.loads((result / "summary.json").read_text())
    assert summary["input_kind"] == "depth" and summary["segmentation"]["up"][1] > 0.99
    kept = sorted((result / "segmentation").glob("person_*.ply"))
    assert len(kept) == 8
    with np.load(result / "result.npz") as r:
        centre = world.mean(1)
        # reconstructed where the person stood (partial views: a few centimetres)
        assert np.abs(r["vertices_clothed"].mean(1) - centre).max() < 0.15
    # the frames after the recording's, from the segmented person
    future = tmp_path / "future"
    assert main(["predict", str(capture), "--depth", "--future", "3", "-o", str(future), "--no-meshes"]) == 0
    with np.load(future / "result.npz") as r:
        assert r["vertices_clothed"].shape == (11, 6890, 3) and r["observed"].sum() == 8
    assert len(list((future / "segmentation").glob("person_*.ply"))) == 8
    # temporal completion of a recording: frames where nobody is in view are completed
    gap = depth.copy()
    gap[:, 3:5][mask[:, 3:5]] = 0.0  # the person unmeasured in frames 3 and 4: only the room is left
    holes = write_capture(tmp_path / "holes", gap, cameras, 30.0, mask)
    assert main(["reconstruct", str(holes), "--depth", "-o", str(tmp_path / "refused"), "--no-meshes"]) == 2
    assert "no person found in frames [3, 4]" in capsys.readouterr().err
    done = tmp_path / "completed"
    args = ["complete", str(holes), "--depth", "--frames", "10", "--iterations", "5", "-o", str(done), "--no-meshes"]
    assert main(args) == 0
    assert "frames [3, 4]" in capsys.readouterr().err
    kept = sorted(p.name for p in (done / "segmentation").glob("person_*.ply"))
    assert kept == [f"person_{t:04d}.ply" for t in (0, 1, 2, 5, 6, 7)]
    with np.load(done / "result.npz") as r:
        assert r["vertices_clothed"].shape == (10, 6890, 3)
        assert r["observed"].tolist() == [True] * 3 + [False] * 2 + [True] * 3 + [False] * 2
        # the completed frames lie between their neighbours, where the person stood
        assert np.abs(r["vertices_clothed"][3:5].mean(1) - world[3:5].mean(1)).max() < 0.2
    assert main(["complete", str(holes), "--depth", "--frames", "5", "-o", str(tmp_path / "short")]) == 2
    assert "shorter than the recording" in capsys.readouterr().err
    # without --depth the folder is not a set of point files
    assert main(["reconstruct", str(capture), "-o", str(tmp_path / "no")]) == 2
    # a box away from the person: nobody is found, and the message says what to do
    far = ["--bbox", "20,0,20,21,2,21"]
    assert main(["reconstruct", str(capture), "--depth", *far, "-o", str(tmp_path / "far")]) == 2
    assert "--bbox limits the search" in capsys.readouterr().err
    assert main(["reconstruct", str(capture), "--bbox", "0,0,0,1,1,1", "-o", str(tmp_path / "nd")]) == 2
    assert "need --depth" in capsys.readouterr().err
    assert main(["reconstruct", str(capture), "--depth", "--bbox", "0,0,0,1,nan,1", "-o", str(tmp_path / "b")]) == 2
    assert main(["reconstruct", str(capture), "--depth", "--bbox", "1,0,0,0,1,1", "-o", str(tmp_path / "b")]) == 2
    assert not (tmp_path / "far").exists() and not (tmp_path / "b").exists()  # nothing written on refusal


@pytest.mark.parametrize("command", ["reconstruct", "fit", "complete", "predict"])
def test_one_sided_point_files_are_read_as_partial(scans, tmp_path, monkeypatch, command):
    """--one-sided: the applications reconstruct the point files as partial (one-sided) input,
    the flag the model's one-sided estimator and the observed-to-surface term key on; without it
    they are whole clouds."""
    import h4d.apps.reconstruct as rec

    calls = []

    class Stop(Exception):
        pass

    def recording(*args, **kwargs):
        calls.append(kwargs["partial"])
        raise Stop

    monkeypatch.setattr(rec, "reconstruct", recording)
    for flag in (["--one-sided"], []):
        with pytest.raises(Stop):
            main([command, str(scans), "-o", str(tmp_path / "out"), *flag])
    assert calls == [True, False]
