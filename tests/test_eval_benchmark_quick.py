"""`h4d eval --tasks all --quick` with the shipped model on the embedded default (built with
the full open-smpl body): every task runs, the tables and the noise curve are written, and
the ranges hold that a broken model or pipeline would miss."""

from __future__ import annotations

import hashlib
import json

import pytest

from h4d.cli.main import main
from h4d.paths import shipped_checkpoint

CHECKPOINT = shipped_checkpoint()


@pytest.mark.slow
@pytest.mark.skipif(CHECKPOINT is None, reason="no shipped checkpoint")
def test_quick_benchmark(tmp_path):
    data = tmp_path / "open4d"
    assert main(["data", "build", "--embedded", "--points", "1024", "--out", str(data)]) == 0
    out = tmp_path / "bench"
    assert (
        main(
            [
                "eval",
                str(CHECKPOINT),
                "--data",
                str(data),
                "--tasks",
                "all,captures",
                "--quick",
                "--split",
                "test,novel",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    results = json.loads((out / "benchmark.json").read_text())
    assert results["checkpoint_sha256"] == hashlib.sha256(CHECKPOINT.read_bytes()).hexdigest()  # the file measured
    test, novel = results["splits"]["test"], results["splits"]["novel"]
    assert set(test) == {
        "recovery",
        "reconstruction",
        "retargeting",
        "completion",
        "prediction",
        "spatial",
        "noise",
        "sequences",
        "runtime",
        "captures",
    }
    assert set(novel) == {"recovery", "novel"}

    recovery = test["recovery"]
    model = recovery["H4D stage 2"]
    assert model["windows"] == 8
    assert model["pve_mm"] < 0.85 * recovery["mean pose"]["pve_mm"]  # the trained model beats a constant body
    surface = test["reconstruction"]["surface"]
    assert 0.3 < surface["iou"] <= 1.0 and 5.0 < surface["chamfer_l1_mm"] < 60.0
    assert test["retargeting"]["H4D (code swap)"]["pve_mm"] < 250.0
    completion = test["completion"]
    slerp = completion["per-frame fit + slerp"]
    for method in ("H4D fitting", "H4D feed-forward"):
        assert completion[method]["pve_mm"] < 250.0
        assert completion[method]["accel_error_mm"] < slerp["accel_error_mm"]  # the temporal model is smooth
    prediction = test["prediction"]
    assert prediction["H4D fitting"]["pve_mm"] < prediction["per-frame fit + constant velocity"]["pve_mm"]
    assert test["noise"]["20"]["H4D fitting"]["pve_mm"] < 300.0
    depth = test["spatial"]["H4D fitting (depth)"]
    assert depth["windows"] == 2 and 0.2 < depth["iou"] <= 1.0 and depth["pve_mm"] < 300.0
    assert novel["novel"]["H4D fitting"]["windows"] == 2
    seams = test["sequences"]
    if seams["overlap 10"]["windows"]:  # the embedded clips may be too short for 90-frame sequences
        assert seams["overlap 10"]["pve_mm"] < 250.0
    assert 0.0 < test["runtime"]["forward_s"] < 30.0
    captures = test["captures"]
    assert set(captures) - {"seconds"} == {"clean points", "4 cameras, room", "1 camera, room"}  # --quick's setups
    assert captures["clean points"]["windows"] == 1 and captures["clean points"]["pve_mm"] < 250.0
    for setup in ("clean points", "4 cameras, room"):  # the fit from the feed-forward start, and the surface
        row = captures[setup]
        assert row["fit_pve_mm"] < row["pve_mm"] + 25.0 and 0.2 < row["fit_iou"] <= 1.0, setup
        assert 0.2 < row["iou"] <= 1.0, setup
    for setup in ("4 cameras, room", "1 camera, room"):
        # quarter-size images (--quick): the person is still found and reconstructed
        assert captures[setup]["precision"] > 0.9 and captures[setup]["recall"] > 0.8, setup
        assert captures[setup]["reconstructed_windows"] == 1 and captures[setup]["pve_mm"] < 300.0

    text = (out / "benchmark.md").read_text()
    for heading in (
        "I. 4D reconstruction",
        "II. Shape & motion recovery",
        "III. Temporal completion",
        "Noise robustness",
        "Novel motions",
        "Run time",
        "Sequences longer",
        "Depth recordings",
    ):
        assert heading in text
    assert (out / "noise.png").read_bytes()[:4] == b"\x89PNG"


def test_task_caps_parse_and_apply():
    from h4d.cli.eval import _task_windows, _tasks
    from h4d.errors import InputError
    from h4d.eval.benchmark import TASKS
    from h4d.eval.tasks import TaskOptions

    assert _tasks("all") == TASKS and _tasks("recovery, noise") == ("recovery", "noise")
    assert _tasks("all,captures") == (*TASKS, "captures") and _tasks("noise,all")[0] == "noise"
    assert _tasks("ablations,noise") == ("ablations", "noise")
    with pytest.raises(InputError, match="unknown tasks"):
        _tasks("recovery,dance")
    caps = _task_windows("reconstruction=30, noise=5")
    assert caps == {"reconstruction": 30, "noise": 5}
    options = TaskOptions(windows=7, task_windows=caps)
    assert (
        options.cap("noise_robustness") == 5 and options.cap("reconstruction") == 30 and options.cap("prediction") == 7
    )
    with pytest.raises(InputError, match="TASK=N"):
        _task_windows("noise=lots")


def test_a_split_with_none_of_the_tasks_is_left_out_and_none_at_all_refused(tmp_path):
    from h4d.errors import InputError
    from h4d.eval.benchmark import run_benchmark, split_plan

    plan, notes = split_plan(("sequences", "noise"), ("test", "test_id", "novel"))
    assert plan == {"test": ("sequences", "noise"), "test_id": ("noise",)}
    assert len(notes) == 1 and "split 'novel' left out" in notes[0] and "it runs recovery, novel" in notes[0]
    # the run times once: on test when asked, else on the first split
    assert split_plan(("runtime",), ("test", "test_id"))[0] == {"test": ("runtime",)}
    assert split_plan(("runtime",), ("test_id", "novel"))[0] == {"test_id": ("runtime",)}
    # nothing to run anywhere: refused before anything is read (the folder does not exist)
    with pytest.raises(InputError, match="split 'test_id' left out.*none of sequences.*nothing to run"):
        run_benchmark(None, 2, tmp_path / "absent", tasks=("sequences",), splits=("test_id",))
