"""The scripts in examples/ run as a user runs them (a subprocess, from another folder) and
write what they say. With $H4D_WHEEL_BIN (scripts/wheel_check.sh) they run on the installed
wheel instead of this checkout."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from h4d.paths import shipped_checkpoint
from h4d.viz.gltf import read_glb_sequence

from conftest import find_shared_data, wheel_bin

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
needs_model = pytest.mark.skipif(shipped_checkpoint() is None, reason="no shipped checkpoint")


def run(script: str, *args: str, cwd: Path) -> str:
    python = str(wheel_bin() / "python") if wheel_bin() else sys.executable
    done = subprocess.run([python, str(EXAMPLES / script), *args], cwd=cwd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


@pytest.mark.shared_data
def test_bvh_to_glb(tmp_path):
    bvh = find_shared_data() / "cmu" / "bvh" / "05" / "05_01.bvh"
    out = run("bvh_to_glb.py", str(bvh), "-o", "walk.glb", "--seconds", "2", cwd=tmp_path)
    vertices, faces, fps = read_glb_sequence(tmp_path / "walk.glb")
    assert vertices.shape == (60, 6890, 3) and fps == pytest.approx(30.0) and "60 of" in out
    assert 1.3 < vertices[0, :, 1].max() - vertices[0, :, 1].min() < 2.1  # a person standing, in metres


@needs_model
def test_reconstruct_folder_demo(tmp_path):
    out = run("reconstruct_folder.py", "--demo", "-o", "rec", cwd=tmp_path)
    with np.load(tmp_path / "rec" / "result.npz") as r:
        assert r["vertices_clothed"].shape == (30, 6890, 3)
        # the demo body stands 1 m in front of the origin (pelvis about (0, 0.95, 1)): found there
        assert np.linalg.norm(r["keypoints"][:, 0].mean(0) - [0.0, 0.95, 1.0]) < 0.2
    vertices, _, _ = read_glb_sequence(tmp_path / "rec" / "clothed.glb")
    assert vertices.shape == (30, 6890, 3) and "30 frames in 1 window(s)" in out


@needs_model
def test_retarget_person_demo(tmp_path):
    import torch

    import h4d

    run("retarget_person.py", "--demo", "-o", "rt", cwd=tmp_path)
    body = h4d.BodyModel.load("open-smpl")
    heights = {}
    for name, size in (("tall", 2.0), ("short", -2.0)):
        betas = torch.zeros(1, 10)
        betas[0, 0] = size
        with torch.no_grad():
            v = body(betas, torch.zeros(1, 72)).vertices[0].numpy()
        heights[name] = v[:, 1].max() - v[:, 1].min()
    with np.load(tmp_path / "rt" / "result.npz") as r:
        v = r["vertices_naked"]
        height = (v[..., 1].max(-1) - v[..., 1].min(-1)).max()  # the tallest frame: standing straight
        steps = np.abs(r["poses"][:, 3]).max()  # the left hip swings, as in the motion sequence
    assert abs(height - heights["tall"]) < abs(height - heights["short"]), (height, heights)
    assert steps > 0.2
