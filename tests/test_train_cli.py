"""`h4d lmm fit` and `h4d train` command lines."""

from __future__ import annotations

import numpy as np
import pytest

from h4d.cli.main import main
from h4d.model.lmm import LinearMotionModel


def test_lmm_fit_cli(toy_dataset, tmp_path, capsys):
    root = toy_dataset[0]
    out = tmp_path / "lmm.npz"
    assert main(["lmm", "fit", "--data", str(root), "--variance", "0.8", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    lmm = LinearMotionModel.load(out)
    assert f"{lmm.num_rot:4d} of 87 components" in text and f"{lmm.num_body:4d} of 2001 components" in text
    assert lmm.threshold_rot == 0.8 and lmm.threshold_body == 0.8
    assert np.sum(lmm.explained_variance_ratio_body[: lmm.num_body]) >= 0.8
    assert np.sum(lmm.explained_variance_ratio_body[: lmm.num_body - 1]) < 0.8  # the fewest that reach it
    png = out.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_errors_name_the_problem(toy_dataset, tmp_path, capsys):
    assert main(["lmm", "fit", "--data", str(tmp_path), "-o", str(tmp_path / "x.npz")]) == 2
    assert "manifest.json is missing" in capsys.readouterr().err
    assert main(["lmm", "fit", "--data", str(toy_dataset[0]), "--variance", "1.5", "-o", str(tmp_path / "x.npz")]) == 2
    assert "argument --variance: must be in (0, 1]" in capsys.readouterr().err
    assert main(["train", "--stage", "1", "--data", str(tmp_path), "--out", str(tmp_path / "run")]) == 2
    assert "not a built dataset folder" in capsys.readouterr().err
    args = ["train", "--config", "tiny", "--stage", "1", "--data", str(toy_dataset[0]), "--out", str(tmp_path / "r")]
    assert main(args + ["--set", "train.stage1.lrr=1"]) == 2
    assert "unknown config key 'train.stage1.lrr'" in capsys.readouterr().err
    # the shipped tiny config names open-smpl-lite, not the toy body the dataset was built with
    assert main(args + ["--steps", "1"]) == 2
    assert "fingerprint" in capsys.readouterr().err


def test_resume_without_config_reads_the_run_folder(tmp_path):
    import argparse

    from h4d.cli.train import resolve_config
    from h4d.config import save_yaml, to_dict
    from h4d.train.config import load_run_config

    run = tmp_path / "run"
    config = load_run_config("tiny", ["train.stage1.lr=5e-4", "model.shape_comp.block_widths=[16, 16]"])
    save_yaml(run / "config.yaml", config)
    args = argparse.Namespace(config=None, set=[], out=run, resume=True)
    assert to_dict(resolve_config(args)) == to_dict(config)
    args = argparse.Namespace(config=None, set=[], out=run, resume=False)
    assert to_dict(resolve_config(args)) == to_dict(load_run_config("paper"))


def test_a_checkpoint_from_before_a_new_config_field_still_resumes():
    from h4d.config import to_dict
    from h4d.errors import CheckpointError
    from h4d.model import checkpoint as ckpt
    from h4d.train.config import RunConfig
    from h4d.train.trainer import _with_defaults

    current = to_dict(RunConfig())
    old = to_dict(RunConfig())
    del old["model"]["encoder"]["frame_smoothing"]  # written before the field existed
    payload = {"config": old, "path": "old.pt"}
    with pytest.raises(CheckpointError, match="frame_smoothing"):
        ckpt.check_config(payload, current)
    ckpt.check_config(_with_defaults(payload), current)  # the default keeps the old behaviour
    changed = to_dict(RunConfig())
    changed["model"]["encoder"]["gru_hidden"] = 7
    with pytest.raises(CheckpointError, match="gru_hidden"):
        ckpt.check_config(_with_defaults({"config": changed, "path": "x.pt"}), current)
