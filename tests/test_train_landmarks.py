"""h4d.train.landmarks: a run stopped and resumed writes what the uninterrupted run writes;
checkpoints load back; attach builds an H4D whose codes come from the landmark fit."""

import json

import pytest
import torch

from h4d.data.frame_cache import build_frame_cache
from h4d.errors import InputError
from h4d.model.landmark_net import LandmarkNetConfig
from h4d.train.landmarks import LandmarkTrainConfig, evaluate_landmark_net, load_landmark_net, train_landmarks
from conftest import toy_pose_offsets

SMALL = LandmarkNetConfig(point_widths=(16, 32), global_width=32, head_widths=(32, 16))


@pytest.fixture(scope="module")
def toy_frames(toy_dataset, toy_body, tmp_path_factory):
    root, _, _ = toy_dataset
    out = tmp_path_factory.mktemp("frames") / "cache"
    build_frame_cache(
        root, out, frames=48, points=64, seed=2, progress=False, body=toy_body, pose_offsets_fn=toy_pose_offsets
    )
    return root, out


def _config(steps: int) -> LandmarkTrainConfig:
    return LandmarkTrainConfig(
        net=SMALL, steps=steps, batch_size=4, n_points=32, val_every=3, val_windows=2, weight_loss=1.0
    )


def test_resume_writes_what_the_uninterrupted_run_writes(toy_frames, toy_body, tmp_path):
    root, cache = toy_frames
    options = {"body": toy_body, "pose_offsets_fn": toy_pose_offsets, "progress": False}
    whole = train_landmarks(_config(9), cache, root, tmp_path / "whole", **options)
    # stop after 6 steps (a validation boundary), then resume to 9
    first = train_landmarks(_config(9), cache, root, tmp_path / "split", until=6, **options)
    assert first["step"] == 6
    second = train_landmarks(_config(9), cache, root, tmp_path / "split", resume=True, **options)
    assert second["step"] == 9
    strip = lambda h: [{k: v for k, v in r.items() if k != "seconds"} for r in h]  # noqa: E731
    assert strip(second["history"]) == strip(whole["history"])
    assert second["best_landmark_mm"] == whole["best_landmark_mm"]
    a = torch.load(tmp_path / "whole" / "best.pt", weights_only=False)
    b = torch.load(tmp_path / "split" / "best.pt", weights_only=False)
    assert a["step"] == b["step"]
    for name, tensor in a["state"].items():
        assert torch.equal(tensor, b["state"][name]), name
    history = json.loads((tmp_path / "split" / "history.json").read_text())
    assert [r["step"] for r in history] == [3, 6, 9]
    # the best checkpoint is the one with the lowest validation error
    best_step = min(history, key=lambda r: r["landmark_mm"])["step"]
    assert b["step"] == best_step


def test_a_run_is_not_overwritten_and_resume_needs_the_same_config(toy_frames, toy_body, tmp_path):
    root, cache = toy_frames
    options = {"body": toy_body, "pose_offsets_fn": toy_pose_offsets, "progress": False}
    train_landmarks(_config(3), cache, root, tmp_path / "run", **options)
    with pytest.raises(InputError, match="already holds a run"):
        train_landmarks(_config(3), cache, root, tmp_path / "run", **options)
    other = _config(6)
    other.lr = 5e-3
    with pytest.raises(InputError, match="another config"):
        train_landmarks(other, cache, root, tmp_path / "run", resume=True, **options)
    with pytest.raises(InputError, match="no last.pt"):
        train_landmarks(_config(3), cache, root, tmp_path / "nothing", resume=True, **options)


def test_checkpoints_load_and_evaluate(toy_frames, toy_body, tmp_path):
    root, cache = toy_frames
    train_landmarks(
        _config(3), cache, root, tmp_path / "run", body=toy_body, pose_offsets_fn=toy_pose_offsets, progress=False
    )
    net, payload = load_landmark_net(tmp_path / "run" / "best.pt")
    assert payload["step"] == 3 and not net.training
    scores = evaluate_landmark_net(
        tmp_path / "run" / "best.pt",
        root,
        "test",
        windows=2,
        n_points=32,
        body=toy_body,
        pose_offsets_fn=toy_pose_offsets,
    )
    assert scores["frames"] == 60 and scores["mpjpe24_mm"] > 0 and not scores["one_view"]
    one_view = evaluate_landmark_net(
        tmp_path / "run" / "best.pt",
        root,
        "test",
        2,
        32,
        one_view=True,
        body=toy_body,
        pose_offsets_fn=toy_pose_offsets,
    )
    assert one_view["frames"] == 60 and one_view["one_view"]
    assert abs(one_view["mpjpe24_mm"] - scores["mpjpe24_mm"]) > 0.01  # other points: other answers
    with pytest.raises(InputError, match="stored points per frame"):
        evaluate_landmark_net(
            tmp_path / "run" / "best.pt",
            root,
            "test",
            2,
            10**6,
            one_view=True,
            body=toy_body,
            pose_offsets_fn=toy_pose_offsets,
        )
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="junk.pt"):
        load_landmark_net(tmp_path / "junk.pt")
    with pytest.raises(InputError, match="no such"):
        load_landmark_net(tmp_path / "missing.pt")


def test_val_one_view_scores_best_pt_on_what_one_camera_sees(toy_frames, toy_body, tmp_path):
    """With val_one_view the logged validation is the one-view evaluation of the val windows
    (the same frames `landmarks eval --one-view` scores), so best.pt is chosen on it."""
    root, cache = toy_frames
    options = {"body": toy_body, "pose_offsets_fn": toy_pose_offsets}
    config = _config(6)
    config.val_one_view = True
    result = train_landmarks(config, cache, root, tmp_path / "view", progress=False, **options)
    whole = train_landmarks(_config(6), cache, root, tmp_path / "whole", progress=False, **options)
    best = torch.load(tmp_path / "view" / "best.pt", weights_only=False)
    record = next(r for r in result["history"] if r["step"] == best["step"])
    scored = evaluate_landmark_net(tmp_path / "view" / "best.pt", root, "val", 2, 32, one_view=True, **options)
    assert scored["landmark_mm"] == pytest.approx(record["landmark_mm"], abs=1e-4)
    assert scored["mpjpe24_mm"] == pytest.approx(record["mpjpe24_mm"], abs=1e-4)
    # the same weights at every step (the training draws do not depend on validation), other scores
    assert [r["train_landmark_mm"] for r in result["history"]] == [r["train_landmark_mm"] for r in whole["history"]]
    assert all(abs(a["landmark_mm"] - b["landmark_mm"]) > 0.01 for a, b in zip(result["history"], whole["history"]))


def test_init_starts_from_a_checkpoint_and_old_runs_still_resume(toy_frames, toy_body, tmp_path):
    from h4d.data.frame_cache import FrameAugment

    root, cache = toy_frames
    options = {"body": toy_body, "pose_offsets_fn": toy_pose_offsets, "progress": False}
    train_landmarks(_config(3), cache, root, tmp_path / "a", **options)
    start = torch.load(tmp_path / "a" / "last.pt", weights_only=False)["state"]
    # a warm restart with a learning rate too small to move: its weights are the start's
    warm = _config(3)
    warm.lr, warm.lr_final, warm.init = 1e-12, 1e-12, str(tmp_path / "a" / "last.pt")
    warm.augment = FrameAugment(yaw=True, mirror=1.0, tilt_deg=10.0)
    train_landmarks(warm, cache, root, tmp_path / "b", **options)
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=False)
    assert b["config"]["init"] == warm.init and b["config"]["augment"]["mirror"] == 1.0
    for name, tensor in start.items():
        assert torch.allclose(tensor, b["state"][name], atol=1e-6), name
    cold = _config(3)
    cold.lr, cold.lr_final = 1e-12, 1e-12
    train_landmarks(cold, cache, root, tmp_path / "c", **options)
    c = torch.load(tmp_path / "c" / "last.pt", weights_only=False)["state"]
    assert any(not torch.allclose(start[n], c[n], atol=1e-3) for n in start)  # the test can fail
    other = _config(3)
    other.net = LandmarkNetConfig(point_widths=(8, 16), global_width=16, head_widths=(16, 8))
    other.init = str(tmp_path / "a" / "last.pt")
    with pytest.raises(InputError, match="cannot widen"):  # narrower than the start
        train_landmarks(other, cache, root, tmp_path / "d", **options)
    # wider than the start: it begins as the start's function, so with a rate too small to
    # move it validates exactly as the start did
    wide = _config(3)
    wide.net = LandmarkNetConfig(point_widths=(24, 48), global_width=64, head_widths=(64, 32))
    wide.lr, wide.lr_final, wide.init = 1e-12, 1e-12, str(tmp_path / "a" / "last.pt")
    widened = train_landmarks(wide, cache, root, tmp_path / "e", **options)
    before = torch.load(tmp_path / "a" / "last.pt", weights_only=False)["history"][-1]
    assert widened["history"][-1]["landmark_mm"] == pytest.approx(before["landmark_mm"], abs=1e-3)
    assert torch.load(tmp_path / "e" / "last.pt", weights_only=False)["state"]["out.weight"].shape[1] == 32
    # a run written before `init`, `mirror` and `tilt_deg` existed resumes with their defaults
    last = tmp_path / "a" / "last.pt"
    payload = torch.load(last, weights_only=False)
    del payload["config"]["init"]
    del payload["config"]["augment"]["mirror"], payload["config"]["augment"]["tilt_deg"]
    torch.save(payload, last)
    resumed = train_landmarks(_config(6), cache, root, tmp_path / "a", resume=True, **options)
    assert resumed["step"] == 6


def _train_cli(tmp_path, *options: str) -> int:
    from h4d.cli.main import main

    return main(
        ["landmarks", "train", "--cache", str(tmp_path), "--data", str(tmp_path), "--out", str(tmp_path / "r")]
        + list(options)
    )


@pytest.mark.parametrize(
    "change", [["--mirror", "0.5"], ["--view", "0.3"], ["--head-widths", "512,256"], ["--global-width", "512"]]
)
def test_the_cli_refuses_config_changes_on_resume(tmp_path, capsys, change):
    assert _train_cli(tmp_path, "--resume", *change) != 0
    assert change[0] in capsys.readouterr().err


@pytest.mark.parametrize("bad", ["0,64", "64,x", "", "64,,32", "70000"])
def test_the_cli_refuses_bad_widths(tmp_path, capsys, bad):
    assert _train_cli(tmp_path, "--head-widths", bad) == 2
    assert "--head-widths" in capsys.readouterr().err


def test_attach_rebuilds_the_shipped_model_from_the_committed_estimators(tmp_path):
    """The shipped model's two estimators are the committed checkpoints: attached to it again
    (checkpoints/landmarks-resume.pt for whole clouds, landmarks-view4.pt for one-sided input,
    8 test-time turns) and exported in float16, every weight and the config come back bit for
    bit; attached without the view estimator, the model has none."""
    from pathlib import Path

    from h4d.model.checkpoint import export_model, load_checkpoint
    from h4d.paths import shipped_checkpoint
    from h4d.train.landmarks import attach_landmarks

    root = Path(__file__).resolve().parents[1] / "checkpoints"
    shipped = shipped_checkpoint()
    attach_landmarks(
        shipped,
        root / "landmarks-resume.pt",
        tmp_path / "both.pt",
        overrides=["model.encoder.landmark_turns=8"],
        view_checkpoint=root / "landmarks-view4.pt",
    )
    export_model(tmp_path / "both.pt", tmp_path / "both16.pt", half=True)
    rebuilt, original = load_checkpoint(tmp_path / "both16.pt"), load_checkpoint(shipped)
    assert rebuilt["config"]["model"] == original["config"]["model"]
    assert rebuilt["config"]["model"]["encoder"]["view_landmarks"] is True
    assert sorted(rebuilt["model"]) == sorted(original["model"])
    for name, tensor in original["model"].items():
        assert rebuilt["model"][name].dtype == tensor.dtype and torch.equal(rebuilt["model"][name], tensor), name
    assert rebuilt["config"]["model"]["encoder"]["landmark_turns"] == 8
    view, _ = load_landmark_net(root / "landmarks-view4.pt")
    for name, tensor in view.state_dict().items():
        assert torch.equal(rebuilt["model"][f"encoder.view_landmark_net.{name}"].float(), tensor.half().float()), name
    attach_landmarks(shipped, root / "landmarks-resume.pt", tmp_path / "one.pt")
    single = load_checkpoint(tmp_path / "one.pt")
    assert single["config"]["model"]["encoder"]["view_landmarks"] is False
    assert not any(k.startswith("encoder.view_landmark_net.") for k in single["model"])
    assert "view_landmarks_from" not in single["extra"]
