"""The ablation table: each model is named by the switch it turns off and scored the same way;
a switch that does not touch the body leaves the body scores unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.eval.ablations import ablation_name, ablation_study
from h4d.eval.report import ablation_markdown
from h4d.eval.tasks import TaskOptions
from h4d.fit.autodecode import FitConfig
from h4d.model.config import H4DConfig


@pytest.mark.parametrize(
    "switch, name",
    [
        ({}, "H4D (full)"),
        ({"use_lmm": False, "encoder": None}, "−LMM"),
        ({"use_motion_comp": False}, "−Motion c_a"),
        ({"temporal_encoder": "pointnet"}, "−GRU Enc."),
        ({"use_shape_comp": False}, "−Shape c_a"),
        ({"use_shape_comp": False, "shape_comp_gru": False}, "−Shape c_a"),  # no decoder: its type does not count
        ({"shape_comp_gru": False}, "per-frame offset decoder"),
        ({"use_motion_comp": False, "temporal_encoder": "pointnet"}, "−Motion c_a, −GRU Enc."),
    ],
)
def test_ablation_names(switch, name):
    from h4d.model.config import EncoderConfig

    if "encoder" in switch:  # -LMM needs the motion code without the per-frame LMM projection
        switch = {**switch, "encoder": EncoderConfig(motion_from_frames=False)}
    assert ablation_name(H4DConfig(**switch)) == name


def test_ablation_study_scores_each_model(toy_dataset, toy_body, toy_model, tmp_path):
    from h4d.apps.reconstruct import reconstruct_window
    from h4d.data.dataset import Open4DDataset
    from h4d.model.h4d import H4D
    from conftest import toy_pose_offsets

    root = toy_dataset[0]
    config = H4DConfig.narrow(use_shape_comp=False)
    no_shape = H4D(config, toy_body, toy_model.lmm).eval()
    missing, unexpected = no_shape.load_state_dict(toy_model.state_dict(), strict=False)
    assert not missing and all(k.startswith("shape_comp.") for k in unexpected)  # the same network but Shape-Comp
    options = TaskOptions(
        windows=2,
        surface_frames=2,
        surface_points=3000,
        n_points=256,
        progress=False,
        fit=FitConfig.fast(coarse_iterations=2, iterations=1),
        init="encoder",
    )
    study = ablation_study(
        {"full.pt": (toy_model, 2), "no_shape.pt": (no_shape, 2)},
        root,
        "test",
        options,
        noise_levels=(0, 20),
        pose_offsets_fn=toy_pose_offsets,
    )
    full, ablated = study["rows"]["full.pt"], study["rows"]["no_shape.pt"]
    assert (full["name"], ablated["name"]) == ("H4D (full)", "−Shape c_a") and study["split"] == "test"
    assert full["recovery"]["windows"] == 2 and full["surface"]["windows"] == 2
    # Shape-Comp does not move the naked body: the body scores agree, the clothing does not
    for key in ("pve_mm", "mpjpe_mm", "pa_mpjpe_mm"):
        assert ablated["recovery"][key] == pytest.approx(full["recovery"][key], rel=1e-5)
    assert "offsets_mm" in full["recovery"] and "offsets_mm" not in ablated["recovery"]
    # without Shape-Comp the clothed mesh is the naked body: its error against the clothed truth
    dataset = Open4DDataset(root, "test", n_points=None, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    errors = []
    for index in range(2):
        item = dataset[index]
        result = reconstruct_window(
            no_shape,
            list(item["points"].numpy()),
            np.ones(30, bool),
            2,
            n_points=256,
            seed=index,
            known_translation=np.zeros((30, 3)),
        )
        errors.append(np.linalg.norm(result.vertices_naked - item["vertices_clothed"].numpy(), axis=-1).mean() * 1000)
    assert ablated["surface"]["clothed_vertex_error_mm"] == pytest.approx(np.mean(errors), rel=1e-4)
    assert ablated["surface"]["clothed_vertex_error_mm"] != pytest.approx(full["surface"]["clothed_vertex_error_mm"])
    assert 0.0 <= full["surface"]["iou"] <= 1.0 and full["surface"]["chamfer_l1_mm"] > 0
    assert set(full["noise"]) == {"0", "20"} and full["noise"]["20"]["windows"] >= 1
    assert torch.isfinite(torch.tensor(full["noise"]["20"]["pve_mm"]))

    # the report writes its own files and never touches the checkpoints it names
    from h4d.eval.benchmark import machine
    from h4d.eval.report import write_report

    for name in ("full.pt", "no_shape.pt"):
        (tmp_path / name).write_bytes(b"weights")
    named = {"split": "test", "rows": {str(tmp_path / k): v for k, v in study["rows"].items()}}
    results = {
        "checkpoint": str(tmp_path / "full.pt"),
        "stage": 2,
        "machine": machine(),
        "options": {},
        "splits": {"test": {}},
        "ablations": named,
    }
    written = write_report(results, tmp_path / "report")
    assert sorted(p.name for p in written) == ["benchmark.json", "benchmark.md", "noise.png"]
    assert (tmp_path / "report" / "noise.png").read_bytes()[:4] == b"\x89PNG"
    assert all((tmp_path / n).read_bytes() == b"weights" for n in ("full.pt", "no_shape.pt"))

    text = ablation_markdown(study)
    assert "| H4D (full) | `full.pt` |" in text and "| −Shape c_a | `no_shape.pt` |" in text
    assert "PVE σ=20" in text and text.count("\n|") == 4  # header, rule and one row per model
