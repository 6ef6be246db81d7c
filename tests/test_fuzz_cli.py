"""Hostile command lines (issue 9): every one is a clear error, exit code 2, with a message that
names the file or the option, and nothing is written. The inputs are generated here: empty,
text and truncated files under every input's name, folders where files go and files where
folders go, and numbers that mean nothing (0, negative, NaN)."""

from __future__ import annotations

import numpy as np
import pytest

from h4d.cli.main import main


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    (root / "empty.npz").write_bytes(b"")
    (root / "text.npz").write_text("hello")
    (root / "text.pt").write_text("hello")
    (root / "text.bvh").write_text("hello")
    (root / "a_folder").mkdir()
    frames = root / "frames"
    frames.mkdir()
    rng = np.random.default_rng(0)
    for t in range(3):
        np.save(frames / f"{t:03d}.npy", 0.3 * rng.normal(size=(200, 3)))  # person-sized (~1.8 m)
    nan_frames = root / "nan_frames"
    nan_frames.mkdir()
    bad = rng.normal(size=(200, 3))
    bad[7] = np.nan
    for t in range(3):
        np.save(nan_frames / f"{t:03d}.npy", bad)
    np.savez(root / "clip_nan.npz", poses=np.full((4, 72), np.nan), trans=np.zeros((4, 3)), fps=np.float32(30))
    np.savez(root / "clip_70.npz", poses=np.zeros((4, 70)), trans=np.zeros((4, 3)), fps=np.float32(30))
    np.savez(root / "amass_fps.npz", poses=np.zeros((4, 72)), trans=np.zeros((4, 3)), mocap_framerate=np.array(-3.0))
    np.savez(root / "amass_69.npz", poses=np.zeros((4, 69)), trans=np.zeros((4, 3)), mocap_framerate=np.array(60.0))
    (root / "map.yaml").write_text("pelvis: Hips\nleft_hip: [1, 2\n")
    (root / "bvh_time.bvh").write_text(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
        " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0\n0 0 0\n0 0 0\n"
    )
    np.savez(root / "result.npz", vertices_clothed=np.zeros((2, 5, 3)), faces=np.array([[0, 1, 99]]))
    return root


# (command line with {h} for the hostile folder, text the error must contain)
CASES = [
    ("reconstruct {h}/a_folder -o {h}/out", "no frame files"),
    ("reconstruct {h}/nan_frames -o {h}/out", "NaN"),
    ("reconstruct {h}/frames -o {h}/text.npz", "-o must be a folder"),
    ("reconstruct {h}/frames -o {h}/out --checkpoint {h}/text.pt", "text.pt"),
    ("reconstruct {h}/frames -o {h}/out --points-per-mesh 0", "--points-per-mesh"),
    ("reconstruct {h}/frames -o {h}/out --overlap 99", "overlap"),
    ("reconstruct {h}/frames -o {h}/out --seed -1", "--seed"),
    ("retarget {h}/frames {h}/text.bvh -o {h}/out", "text.bvh"),
    ("predict {h}/frames -o {h}/out --future -3", "future"),
    ("view {h}/text.npz -o {h}/v.html --no-open", "text.npz"),
    ("view {h}/clip_nan.npz -o {h}/v.html --no-open", "NaN"),
    ("view {h}/result.npz -o {h}/v.html --no-open", "faces must index the 5 vertices"),
    ("view {h}/frames --fps nan -o {h}/v.html --no-open", "--fps"),
    ("export {h}/empty.npz --format npz -o {h}/e.npz", "empty.npz"),
    ("export {h}/a_folder --format ply -o {h}/e", "result.npz"),
    ("body info {h}/text.npz", "pickled"),
    ("body info {h}/empty.npz", "empty.npz"),
    ("data build --data {h}/a_folder --out {h}/db", "MANIFEST.tsv"),
    ("data build --embedded --out {h}/db --points 0", "--points"),
    ("data build --embedded --out {h}/db --fps nan", "--fps"),
    ("data build --embedded --out {h}/text.npz", "not a folder"),
    ("data stats {h}/a_folder", "manifest.json"),
    ("motion import {h}/text.bvh -o {h}/m.npz", "not a BVH file"),
    ("motion import {h}/bvh_time.bvh -o {h}/m.npz", "frame time"),
    ("motion import {h}/amass_fps.npz -o {h}/m.npz", "frame rate"),
    ("motion import {h}/amass_69.npz -o {h}/m.npz", "amass_69.npz"),
    ("motion import {h}/text.bvh -o {h}/a_folder", "is a folder"),
    ("motion import {h}/text.bvh -o {h}/text.npz/m.npz", "it is a file, not a folder"),
    ("motion show {h}/clip_70.npz -o {h}/m.png", "(4, 70)"),
    ("motion show {h}/clip_nan.npz -o {h}/m.png", "NaN"),
    ("train --stage 1 --data {h}/a_folder --out {h}/t", "manifest.json"),
    ("eval {h}/text.pt --data {h}/a_folder", "text.pt"),
    ("eval --mean-pose --data {h}/a_folder --tasks nope", "unknown tasks"),
    ("lmm fit --data {h}/a_folder -o {h}/l.npz", "manifest.json"),
    ("lmm fit --data {h}/a_folder -o {h}/a_folder", "is a folder"),
]


@pytest.mark.parametrize("command, message", CASES, ids=[c for c, _ in CASES])
def test_a_hostile_command_line_is_a_clear_error(hostile, command, message, capsys):
    before = sorted(p.relative_to(hostile) for p in hostile.rglob("*"))
    args = command.format(h=hostile).split()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and message in err, err
    assert sorted(p.relative_to(hostile) for p in hostile.rglob("*")) == before  # nothing written, nothing lost


@pytest.mark.shared_data
def test_hostile_motion_options(hostile, shared_data_root, capsys):
    base = ["motion", "import", "01_01", "--data", str(shared_data_root), "-o", str(hostile / "m.npz")]
    for extra, message in (
        (["--source-fps", "0"], "argument --source-fps: must be in (0, 10000]"),
        (["--fps", "nan"], "argument --fps"),
        (["--reference-frame", "999999"], "--reference-frame"),
        (["--joint-map", str(hostile / "map.yaml")], "map.yaml:3"),
    ):
        assert main(base + extra) == 2
        assert message in capsys.readouterr().err
    assert not (hostile / "m.npz").exists()
