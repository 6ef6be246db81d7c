"""`h4d export`: per-frame meshes, and the AMASS-style npz round trip (export -> import ->
the same poses)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from h4d.body.rotations import axis_angle_to_matrix
from h4d.cli.main import main


@pytest.fixture()
def result(tmp_path):
    rng = np.random.default_rng(0)
    frames = 6
    # smooth motion (the importer repairs frame-to-frame jumps no body makes)
    t = np.arange(frames)[:, None] / 30.0
    poses = (0.5 * np.sin(2 * np.pi * rng.uniform(0.3, 1.0, (1, 72)) * t + rng.uniform(0, 6, (1, 72)))).astype(
        np.float32
    )
    poses[:, 66:] = 0  # SMPL's hand joints: AMASS's SMPL-H layout has fingers there instead
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    path = tmp_path / "result.npz"
    np.savez(
        path,
        vertices_clothed=rng.normal(size=(frames, 4, 3)),
        vertices_naked=rng.normal(size=(frames, 4, 3)),
        faces=faces,
        poses=poses,
        betas=np.repeat(rng.normal(0, 1, (1, 10)), frames, 0),
        translation=rng.normal(0, 1, (frames, 3)),
        observed=np.ones(frames, bool),
    )
    return path


def test_meshes(result, tmp_path):
    out = tmp_path / "meshes"
    assert main(["export", str(result), "--format", "ply", "-o", str(out)]) == 0
    mesh = trimesh.load(out / "clothed_0003.ply", process=False)
    with np.load(result) as r:
        np.testing.assert_allclose(mesh.vertices, r["vertices_clothed"][3], atol=1e-6)
    assert len(list(out.glob("naked_*.ply"))) == 6


def test_amass_npz_round_trip(result, tmp_path):
    from h4d.body.model import BodyModel
    from h4d.motion.smpl_sources import read_amass

    out = tmp_path / "motion.npz"
    assert main(["export", str(result), "--format", "npz", "-o", str(out), "--fps", "30"]) == 0
    with np.load(out) as a, np.load(result) as r:
        assert a["poses"].shape == (6, 156) and a["betas"].shape == (16,) and float(a["mocap_framerate"]) == 30.0
        poses, trans, betas = r["poses"], r["translation"], r["betas"][0]
    body = BodyModel.load("open-smpl")
    with torch.no_grad():
        pelvis = body.rest_joints(torch.as_tensor(betas, dtype=torch.float32)[None])[0, 0].numpy()
    motion = read_amass(out, pelvis=pelvis)  # Z up back to Y up about the same pelvis
    true = axis_angle_to_matrix(torch.as_tensor(poses, dtype=torch.float64).reshape(6, 24, 3)).numpy()
    np.testing.assert_allclose(motion.rotations[:, :22], true[:, :22], atol=1e-6)
    np.testing.assert_allclose(motion.root_translation, trans, atol=1e-5)
    # and through the user-facing importer: the same 72-d poses (SMPL-native source, 30 fps)
    imported = tmp_path / "imported.npz"
    assert main(["motion", "import", str(out), "-o", str(imported)]) == 0
    with np.load(imported) as clip:
        back = axis_angle_to_matrix(torch.as_tensor(clip["poses"], dtype=torch.float64).reshape(-1, 24, 3)).numpy()
    assert back.shape[0] == 6
    np.testing.assert_allclose(back[:, :22], true[:, :22], atol=1e-4)


def test_glb_sequence_reloads_exactly(result, tmp_path):
    from h4d.viz.gltf import read_glb_sequence

    out = tmp_path / "glb"
    assert main(["export", str(result), "--format", "glb", "-o", str(out), "--fps", "25"]) == 0
    vertices, faces, fps = read_glb_sequence(out / "clothed.glb")
    with np.load(result) as r:
        np.testing.assert_allclose(vertices, r["vertices_clothed"], atol=1e-4)
        np.testing.assert_array_equal(faces, r["faces"])
    assert fps == pytest.approx(25.0)
    scene = trimesh.load(out / "naked.glb")  # a second library opens it (the base mesh)
    geometry = list(scene.geometry.values())[0] if hasattr(scene, "geometry") else scene
    with np.load(result) as r:
        np.testing.assert_allclose(
            np.sort(geometry.vertices, axis=0), np.sort(r["vertices_naked"][0], axis=0), atol=1e-4
        )


def test_a_frame_rate_that_plays_nothing_is_refused(result, tmp_path, capsys):
    for fps in ("0", "nan", "-30"):
        out = tmp_path / f"glb_{fps}"
        assert main(["export", str(result), "--format", "glb", "--fps", fps, "-o", str(out)]) == 2
        assert "argument --fps: must be in (0, 1000]" in capsys.readouterr().err
        assert not out.exists()


@pytest.mark.parametrize("fmt", ["obj", "ply", "glb", "npz"])
@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda r: r["vertices_clothed"].__setitem__((2, 1, 0), np.nan), "vertices_clothed holds NaN"),
        (lambda r: r["poses"].__setitem__((0, 5), np.inf), "poses holds NaN"),
        (
            lambda r: r.__setitem__("faces", np.array([[0, 1, 9]])),
            "faces must index the 4 vertices: index 9 is outside 0..3",
        ),
        (lambda r: r.__setitem__("faces", np.array([[0, -1, 2]])), "index -1 is outside 0..3"),
        (lambda r: r.__setitem__("translation", r["translation"][:3]), "translation must be (6, 3)"),
        (lambda r: r.__setitem__("vertices_naked", r["vertices_naked"][:, :3]), "must both be (T, V, 3)"),
    ],
)
def test_a_broken_result_writes_nothing(result, tmp_path, capsys, fmt, damage, message):
    with np.load(result) as r:
        arrays = {k: np.array(v) for k, v in r.items()}
    damage(arrays)
    broken = tmp_path / "broken.npz"
    np.savez(broken, **arrays)
    out = tmp_path / ("out.npz" if fmt == "npz" else "out")
    assert main(["export", str(broken), "--format", fmt, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "broken.npz" in err, err
    assert not out.exists()


def test_an_empty_output_name_is_refused(result, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["export", str(result), "--format", "ply", "-o", ""]) == 2
    assert "argument -o/--out: an empty path" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.npz"]
