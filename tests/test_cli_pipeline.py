"""The command line end to end on the embedded default with open-smpl-lite: `h4d data build`,
`data stats`, `data show`, `train` (tiny), `eval recovery`, each on what the previous wrote."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from h4d.cli.main import main


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli") / "open4d"
    assert main(["data", "build", "--embedded", "--body", "open-smpl-lite", "--points", "64", "--out", str(root)]) == 0
    return root


def test_data_build_stats_and_show(built, tmp_path, capsys):
    manifest = json.loads((built / "manifest.json").read_text())
    assert manifest["body"]["name"] == "open-smpl-lite"
    assert main(["data", "stats", str(built)]) == 0
    printed = capsys.readouterr().out
    stats = json.loads((built / "stats.json").read_text())
    windows = np.load(built / "windows.npz")
    clips = np.load(built / "clips.npz")
    # the stats agree with the files they describe, and what is printed is what is written
    assert stats["windows"] == {k: len(windows[k]) for k in windows.files if "." not in k}
    assert set(stats["windows"]) >= {"train", "val", "test", "test_id", "novel"}
    lengths = np.diff(clips["frame_offsets"])
    for split in ("train", "test", "novel"):
        frames = int(lengths[clips["splits"] == split].sum())
        assert stats["motion"][split]["frames"] == frames
        assert f"motion {split:6s}" in printed and f"{frames:8d} frames" in printed
    assert stats["total_hours"] == pytest.approx(lengths.sum() / float(clips["fps"]) / 3600, abs=1e-4)
    assert f"train {len(windows['train'])}" in printed
    png = tmp_path / "w.png"
    assert main(["data", "show", str(built), "--split", "test", "--window", "1", "-o", str(png), "--frames", "3"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["data", "show", str(built), "--split", "test", "--window", "100000", "-o", str(png)]) == 2
    assert "out of range" in capsys.readouterr().err


def test_train_then_eval(built, tmp_path, capsys):
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--config",
                "tiny",
                "--stage",
                "1",
                "--data",
                str(built),
                "--out",
                str(run),
                "--steps",
                "4",
                "--set",
                "train.val_every=4",
            ]
        )
        == 0
    )
    out = tmp_path / "eval.json"
    assert (
        main(
            [
                "eval",
                str(run / "best.pt"),
                "--data",
                str(built),
                "--split",
                "test",
                "--windows",
                "3",
                "--mean-pose",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    result = json.loads(out.read_text())
    assert result["split"] == "test"
    model, baseline = result["results"][str(run / "best.pt")], result["results"]["mean-pose"]
    assert model["checkpoint_sha256"] == hashlib.sha256((run / "best.pt").read_bytes()).hexdigest()
    assert "checkpoint_sha256" not in baseline
    for scores in (model, baseline):
        assert scores["windows"] == 3
        assert 0.0 <= scores["heading_deg"] <= 180.0
    assert baseline["accel_mm"] == pytest.approx(0.0, abs=1e-6)  # a constant pose does not move
    # the baseline's scores recomputed here in numpy from the stored ground truth
    expected = _mean_pose_scores(built, windows=3)
    for key, value in expected.items():
        assert baseline[key] == pytest.approx(value, abs=0.05), key  # mm
    # a 4-step model is a poor model, but a model: its body is a person's size, near the truth
    assert 10.0 < model["pve_mm"] < 1000.0 and 10.0 < model["mpjpe_mm"] < 1000.0
    assert main(["eval", str(run / "best.pt"), "--data", str(built), "--split", "nope"]) == 2
    assert "unknown split" in capsys.readouterr().err


def _h4d(argv: list[str], cwd, capsys) -> tuple[int, str, str]:
    """Run the h4d command: in this process, or with $H4D_WHEEL_BIN the installed wheel's
    `h4d` as a user runs it (scripts/wheel_check.sh). -> (exit code, stdout, stderr)."""
    import os
    import subprocess

    from conftest import wheel_bin

    if wheel_bin() is None:
        code = main(argv)
        captured = capsys.readouterr()
        return code, captured.out, captured.err
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([str(wheel_bin() / "h4d"), *argv], cwd=cwd, capture_output=True, text=True, env=env)
    return done.returncode, done.stdout, done.stderr


@pytest.mark.slow
def test_run_main_job_on_the_embedded_default(tmp_path, capsys):
    """`h4d run`: builds the embedded dataset, previews it, runs every application with the
    shipped model and writes a self-contained report (pictures, viewer pages, meshes); a
    second call reuses the dataset."""
    import re

    from h4d.viz.gltf import read_glb_sequence

    out = tmp_path / "out"
    code, text, _ = _h4d(["run", "--embedded", "--out", str(out)], tmp_path, capsys)
    assert code == 0
    assert "h4d run: report ->" in text
    for name in ("preview.png", "open4d/stats.json", "open4d/manifest.json", "report/index.html"):
        assert (out / name).is_file(), name
    page = (out / "report" / "index.html").read_text()
    for heading in (
        "4D reconstruction (test)",
        "Motion retargeting",
        "Temporal completion",
        "Future prediction",
        "Depth recording with a room",
    ):
        assert heading in page, heading
    targets = re.findall(r"(?:src|href)='([^'#]+)'", page)
    assert len([t for t in targets if t.endswith(".png")]) >= 8 and any(t.endswith(".html") for t in targets)
    for target in targets:
        assert (out / "report" / target).is_file(), target  # every picture, viewer page and mesh is there
    for html in [page] + [p.read_text() for p in (out / "report" / "viewer").glob("*.html")]:
        assert "http://" not in html and "https://" not in html  # opens offline: no CDN, no network
    vertices, faces, fps = read_glb_sequence(out / "report" / "meshes" / "reconstruction_test_clothed.glb")
    assert vertices.shape[0] == 30 and faces.shape[1] == 3
    # a missing model is an error before any work: the main job never quietly does less
    manifest = out / "open4d" / "manifest.json"
    before = manifest.stat().st_mtime_ns
    code, _, err = _h4d(
        ["run", "--embedded", "--out", str(out), "--checkpoint", str(tmp_path / "none.pt")], tmp_path, capsys
    )
    assert code == 2
    assert "none.pt" in err and "checkpoint not found" in err
    assert manifest.stat().st_mtime_ns == before
    # the dataset is reused while its manifest matches its inputs, rebuilt when it no longer does
    import json as _json

    from h4d.cli.run import _same_source

    assert _same_source(manifest, None)
    data = _json.loads(manifest.read_text())
    data["source"]["input_hash"] = {"embedded_motion": "0" * 16}
    manifest.write_text(_json.dumps(data))
    assert not _same_source(manifest, None)


def test_bad_arguments_are_clear_errors(built, tmp_path, capsys):
    show = ["data", "show", str(built), "--split", "test", "-o"]
    for extra, message in ((["--frames", "0"], "--frames"), (["--yaw", "nan"], "--yaw")):
        assert main(show + [str(tmp_path / "w.png")] + extra) == 2
        assert message in capsys.readouterr().err
    assert main(show + [str(tmp_path)]) == 2
    assert "names a folder" in capsys.readouterr().err
    assert main(["eval", "--mean-pose", "--data", str(built), "--points", "0"]) == 2
    assert "argument --points: must be in [1, 1000000]" in capsys.readouterr().err
    assert main(["eval", "--mean-pose", "--data", str(built), "--task-windows", "reconstruction=3"]) == 2
    assert "--task-windows caps the benchmark's tasks" in capsys.readouterr().err  # not silently ignored
    setups = ["eval", "--tasks", "captures", "--data", str(built), "--capture-setups", "1 camera, room; 3 cameras"]
    assert main(setups) == 2
    assert "unknown setups ['3 cameras']; choose from 4 cameras, room; 2 cameras" in capsys.readouterr().err
    run = tmp_path / "never"  # NaN minutes would train forever: refused before the run folder exists
    assert main(["train", "--stage", "1", "--data", str(built), "--out", str(run), "--minutes", "nan"]) == 2
    assert "argument --minutes: must be in (0, inf)" in capsys.readouterr().err and not run.exists()


def test_view_a_dataset_window(built, tmp_path, capsys):
    page = tmp_path / "view" / "window.html"
    assert main(["view", str(built), "--split", "test", "--window", "1", "-o", str(page), "--no-open"]) == 0
    data = (tmp_path / "view" / "window.data.js").read_text()
    assert '"name":"points"' in data and '"name":"clothed"' in data and '"name":"naked"' in data
    assert main(["view", str(built), "--split", "test", "--window", "100000", "-o", str(page), "--no-open"]) == 2
    assert "outside the" in capsys.readouterr().err


def _mean_pose_scores(root, windows: int) -> dict[str, float]:
    """PVE and pelvis-relative MPJPE of the mean training pose (mean shape), computed from
    the dataset's arrays with numpy, independently of h4d.eval."""
    import torch

    from h4d.data.dataset import Open4DDataset
    from h4d.eval.recovery import mean_training_pose

    dataset = Open4DDataset(root, "test", n_points=None)
    body = dataset.body
    with torch.no_grad():
        out = body(torch.zeros(1, body.num_betas), torch.as_tensor(mean_training_pose(root), dtype=torch.float32)[None])
    vertices, keypoints = out.vertices[0].numpy().astype(np.float64), out.keypoints[0].numpy().astype(np.float64)
    pve, mpjpe = [], []
    for i in range(windows):
        item = dataset[i]
        true_v = np.asarray(item["vertices_naked"], np.float64)
        true_k = np.asarray(item["keypoints"], np.float64)
        pve.append(np.mean([np.linalg.norm(vertices - f, axis=-1).mean() for f in true_v]))
        rel_true = true_k - true_k[:, :1]
        rel_pred = keypoints - keypoints[:1]
        mpjpe.append(np.mean([np.linalg.norm(rel_pred - f, axis=-1).mean() for f in rel_true]))
    return {"pve_mm": 1000 * float(np.mean(pve)), "mpjpe_mm": 1000 * float(np.mean(mpjpe))}
