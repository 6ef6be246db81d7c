"""Every .glb h4d writes (morph-target sequences and --skinned armatures, naked and clothed)
passes the Khronos glTF validator with 0 errors and 0 warnings, and the OBJ / PLY exports
reload in trimesh with the same vertices and faces.

The validator is the `gltf-validator` npm package, pinned in tools/gltf-validator (installed by
scripts/test.sh with `npm ci`); without node or the package the validator test skips here and
fails under $CI."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from h4d.body.rotations import matrix_to_axis_angle
from h4d.cli.main import main

from test_viz_gltf_skinned import body_sequence

TOOL = Path(__file__).resolve().parents[1] / "tools" / "gltf-validator"


def validator_missing() -> str | None:
    if shutil.which("node") is None:
        return "node not found"
    if not (TOOL / "node_modules" / "gltf-validator").is_dir():
        return f"gltf-validator not installed (cd {TOOL} && npm ci)"
    return None


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """A 4-frame result exported as glb (morph), glb --skinned, obj and ply."""
    root = tmp_path_factory.mktemp("exports")
    body, betas, rotations, trans, naked, clothed, *_ = body_sequence(frames=4, seed=2)
    poses = matrix_to_axis_angle(torch.as_tensor(rotations)).reshape(4, 72).numpy()
    np.savez(
        root / "result.npz",
        vertices_clothed=clothed,
        vertices_naked=naked,
        faces=body.faces.numpy(),
        poses=poses,
        betas=np.repeat(betas.numpy(), 4, 0),
        translation=trans,
    )
    for fmt, extra in (("glb", []), ("glb", ["--skinned"]), ("obj", []), ("ply", [])):
        out = root / (fmt + ("-skinned" if extra else ""))
        assert main(["export", str(root / "result.npz"), "--format", fmt, "-o", str(out), *extra]) == 0
    return root, naked, clothed, body.faces.numpy()


def test_every_glb_passes_the_khronos_validator(exports):
    missing = validator_missing()
    if missing:
        if os.environ.get("CI"):
            pytest.fail(f"CI is set but {missing}")
        pytest.skip(missing)
    root = exports[0]
    files = sorted(root.glob("glb*/*.glb"))
    assert len(files) >= 4  # naked and clothed, morph and skinned
    done = subprocess.run(
        ["node", str(TOOL / "validate.mjs"), *map(str, files)], capture_output=True, text=True, timeout=300
    )
    reports = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    assert len(reports) == len(files), done.stderr
    for report in reports:
        assert report["numErrors"] == 0 and report["numWarnings"] == 0, report
    assert done.returncode == 0


def test_the_validator_finds_a_broken_glb(exports, tmp_path):
    """The check can fail: a glb whose index buffer points past its vertices is reported."""
    missing = validator_missing()
    if missing:
        pytest.skip(missing)
    from h4d.viz.gltf import GlbBuffer, write_glb

    buf = GlbBuffer()
    positions = buf.add(np.zeros((3, 3), np.float32), 5126, "VEC3", 34962, bounds=True)
    indices = buf.add(np.array([0, 1, 7], np.uint32), 5125, "SCALAR", 34963)
    gltf = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": positions}, "indices": indices, "mode": 4}]}],
    }
    path = write_glb(tmp_path / "broken.glb", gltf, buf)
    done = subprocess.run(["node", str(TOOL / "validate.mjs"), str(path)], capture_output=True, text=True, timeout=120)
    report = json.loads(done.stdout.splitlines()[0])
    assert done.returncode == 1 and report["numErrors"] > 0, report


def test_obj_and_ply_reload_in_trimesh_with_the_same_mesh(exports):
    import trimesh

    root, naked, clothed, faces = exports
    for fmt in ("obj", "ply"):
        files = sorted((root / fmt).rglob(f"*.{fmt}"))
        assert files, fmt
        for path in files:
            mesh = trimesh.load(path, process=False, force="mesh")
            truth = clothed if "clothed" in path.name else naked
            frame = int("".join(c for c in path.stem if c.isdigit())[-4:] or 0)
            assert mesh.vertices.shape == truth[frame].shape and len(mesh.faces) == len(faces), path
            np.testing.assert_allclose(mesh.vertices, truth[frame], atol=1e-5)
            np.testing.assert_array_equal(mesh.faces, faces)
