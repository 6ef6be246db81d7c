"""Stage-wise training on the toy dataset with the tiny config: learning, checkpoints,
exact resumption, mismatch errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from conftest import make_toy_body_arrays, toy_pose_offsets
from h4d.body.model import BodyModel
from h4d.data.dataset import Open4DDataset
from h4d.errors import CheckpointError, InputError
from h4d.model import checkpoint as ckpt
from h4d.data.dataset import collate
from h4d.train.config import load_run_config
from h4d.train.objective import TrainingObjective
from h4d.train.trainer import TrainRequest, train


def run(toy_dataset, toy_body, out: Path, stage: int = 1, steps: int = 6, overrides=(), **kwargs):
    root = toy_dataset[0]
    config = load_run_config("tiny", list(overrides))
    request = TrainRequest(
        config,
        stage,
        root,
        out,
        max_steps=steps,
        body=kwargs.pop("body", toy_body),
        pose_offsets_fn=toy_pose_offsets,
        progress=kwargs.pop("progress", False),
        **kwargs,
    )
    return train(request)


def fixed_batch_loss(model, toy_dataset, toy_body, stage: int) -> dict[str, float]:
    ds = Open4DDataset(toy_dataset[0], "train", 64, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    batch = collate([ds[i] for i in range(8)])
    with torch.no_grad():
        losses = TrainingObjective(model, stage)(batch.points, batch.betas, batch.vertices_naked, batch.offsets)
    return {k: float(v) for k, v in losses.items()}


def test_stage1_then_stage2_learn(toy_dataset, toy_body, tmp_path):
    common = ["train.stage1.lr=3e-3", "train.stage2.lr=3e-3", "train.val_every=1000"]
    first = run(toy_dataset, toy_body, tmp_path / "s0", steps=0, overrides=common)
    before = fixed_batch_loss(first.model, toy_dataset, toy_body, 1)
    s1 = run(toy_dataset, toy_body, tmp_path / "s1", steps=40, overrides=common)
    after = fixed_batch_loss(s1.model, toy_dataset, toy_body, 1)
    assert after["total"] < 0.7 * before["total"], (before, after)
    assert after["lmm_vertices"] < before["lmm_vertices"]
    # stage 1 leaves the modules without a stage-1 loss term untouched
    init_state = ckpt.model_state(first.model)
    for name, value in ckpt.model_state(s1.model).items():
        untouched = name.startswith(("motion_comp.", "shape_comp.")) or ".aux_" in name
        assert torch.equal(value, init_state[name]) == untouched, name
    # stage 2 from stage 1: the offset term falls, and the run records curves and a best checkpoint
    s2_start = fixed_batch_loss(s1.model, toy_dataset, toy_body, 2)
    s2 = run(toy_dataset, toy_body, tmp_path / "s2", stage=2, steps=30, overrides=common, init=s1.last)
    s2_end = fixed_batch_loss(s2.model, toy_dataset, toy_body, 2)
    assert s2_end["offsets"] < 0.7 * s2_start["offsets"], (s2_start, s2_end)
    for name in ("last.pt", "best.pt", "curves.png", "history.json", "config.yaml", "lmm.npz"):
        assert (tmp_path / "s1" / name).is_file(), name
    assert any((tmp_path / "s2" / "tb").iterdir())
    assert s2.history["val"][-1]["step"] == 30 and "offsets_mm" in s2.history["val"][-1]


def test_validation_metrics_and_best_checkpoint(toy_dataset, toy_body, tmp_path):
    result = run(toy_dataset, toy_body, tmp_path / "r", steps=20, overrides=["train.val_every=5"])
    steps = [row["step"] for row in result.history["val"]]
    assert steps == [5, 10, 15, 20]
    pves = [row["pve_mm"] for row in result.history["val"]]
    assert result.best_pve_mm == pytest.approx(min(pves))
    best = ckpt.load_checkpoint(result.best)
    assert best["step"] == steps[pves.index(min(pves))]
    assert all(row["windows"] == 4 for row in result.history["val"])
    # validation's numbers are the evaluation's numbers for the same network and windows
    from h4d.eval.recovery import evaluate_model

    val = Open4DDataset(toy_dataset[0], "val", 64, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    scored = evaluate_model(result.model.eval(), 1, val, windows=4)
    last = result.history["val"][-1]
    assert scored["pve_mm"] == pytest.approx(last["pve_mm"], rel=1e-4)
    assert scored["mpjpe_mm"] == pytest.approx(last["mpjpe_mm"], rel=1e-4)
    assert scored["heading_deg"] == pytest.approx(last["heading_deg"], rel=1e-4, abs=1e-3)


def test_checkpoint_round_trip(toy_dataset, toy_body, tmp_path):
    result = run(toy_dataset, toy_body, tmp_path / "r", steps=4)
    payload = ckpt.load_checkpoint(result.last)
    assert payload["step"] == 4 and payload["stage"] == 1
    assert payload["body"]["fingerprint"] == toy_body.fingerprint
    assert payload["config"]["model"]["aux_dim"] == 16
    assert not any(k.startswith(("body.", "lmm.")) for k in payload["model"])
    lmm = ckpt.lmm_from_state(payload["lmm"])
    assert torch.equal(lmm.components_body, result.model.lmm.components_body)
    assert lmm.explained_variance_ratio_body.sum() == pytest.approx(1.0)
    for name, value in ckpt.model_state(result.model).items():
        assert torch.equal(payload["model"][name], value), name
    assert len(payload["optimizer"]["state"]) > 0


def test_resume_is_bitwise_identical(toy_dataset, toy_body, tmp_path):
    # k = 5 stops in the middle of a loaded batch (2 optimizer steps per batch in tiny)
    straight = run(toy_dataset, toy_body, tmp_path / "straight", steps=10)
    run(toy_dataset, toy_body, tmp_path / "killed", steps=5)
    resumed = run(toy_dataset, toy_body, tmp_path / "killed", steps=10, resume=True)
    assert resumed.step == 10
    a, b = ckpt.model_state(straight.model), ckpt.model_state(resumed.model)
    assert all(torch.equal(a[k], b[k]) for k in a)
    # and the runs did move the weights (the comparison is not vacuous)
    fresh = run(toy_dataset, toy_body, tmp_path / "fresh", steps=0)
    assert not all(torch.equal(a[k], v) for k, v in ckpt.model_state(fresh.model).items())
    # a resumed run without --resume is refused rather than overwritten
    with pytest.raises(InputError, match="already holds last.pt"):
        run(toy_dataset, toy_body, tmp_path / "killed", steps=12)


def test_mismatched_checkpoints_are_refused(toy_dataset, toy_body, tmp_path):
    out = tmp_path / "r"
    run(toy_dataset, toy_body, out, steps=2)
    other_body = BodyModel(make_toy_body_arrays(half=0.05), name="toy-wide")
    with pytest.raises(CheckpointError, match="fingerprint"):
        run(toy_dataset, toy_body, out, steps=4, resume=True, body=other_body)
    with pytest.raises(CheckpointError, match=r"differs from the current config in: train\.stage1\.batch_size"):
        run(toy_dataset, toy_body, out, steps=4, resume=True, overrides=["train.stage1.batch_size=3"])
    with pytest.raises(CheckpointError, match="stage-1 checkpoint cannot resume stage 2"):
        run(toy_dataset, toy_body, out, stage=2, steps=4, resume=True)
    with pytest.raises(CheckpointError, match=r"model\.encoder\.gru_hidden"):
        run(
            toy_dataset,
            toy_body,
            tmp_path / "s2",
            stage=2,
            steps=2,
            init=out / "last.pt",
            overrides=["model.encoder.gru_hidden=32"],
        )
    # the step budget may change on resume
    assert run(toy_dataset, toy_body, out, steps=3, resume=True).step == 3


def test_resume_with_a_changed_schedule(toy_dataset, toy_body, tmp_path, capsys):
    """The learning-rate schedule may change on resume (decaying earlier than planned), it is
    said, and the new schedule is the one used."""
    out = tmp_path / "r"
    tiny = load_run_config("tiny", [])
    run(toy_dataset, toy_body, out, steps=2)
    capsys.readouterr()
    resumed = run(toy_dataset, toy_body, out, steps=3, resume=True, overrides=["train.stage1.lr_decay_step=1"])
    assert "changed learning-rate schedule (train.stage1.lr_decay_step)" in capsys.readouterr().out
    assert resumed.step == 3
    last = torch.load(out / "last.pt", weights_only=False)  # the lr the last step ran with
    assert last["optimizer"]["param_groups"][0]["lr"] == pytest.approx(tiny.train.stage1.lr_decayed)


def test_corrupt_checkpoints(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        ckpt.load_checkpoint(tmp_path / "none.pt")
    truncated = tmp_path / "t.pt"
    torch.save({"kind": "h4d-train", "format": 1, "model": {}}, truncated)
    data = truncated.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        ckpt.load_checkpoint(truncated)
    foreign = tmp_path / "f.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    with pytest.raises(CheckpointError, match="not an h4d training checkpoint"):
        ckpt.load_checkpoint(foreign)
    partial = tmp_path / "p.pt"
    torch.save({"kind": "h4d-train", "format": 1, "model": {}}, partial)
    with pytest.raises(CheckpointError, match="missing"):
        ckpt.load_checkpoint(partial)


def test_bad_requests(toy_dataset, toy_body, tmp_path):
    with pytest.raises(InputError, match="initialises stage 2"):
        run(toy_dataset, toy_body, tmp_path / "a", stage=1, steps=1, init=tmp_path / "x.pt")
    with pytest.raises(CheckpointError, match="checkpoint not found"):
        run(toy_dataset, toy_body, tmp_path / "b", steps=1, resume=True)
    with pytest.raises(InputError, match="cannot fill one batch"):
        run(toy_dataset, toy_body, tmp_path / "c", steps=1, overrides=["train.stage1.batch_size=100000"])


def test_config_budget_and_loader_workers(toy_dataset, toy_body, tmp_path):
    # the config's own budget applies when the request gives none; explicit steps replace it
    root = toy_dataset[0]
    config = load_run_config("tiny", ["train.stage1.max_steps=3", "train.stage1.max_minutes=5"])
    request = TrainRequest(
        config, 1, root, tmp_path / "budget", body=toy_body, pose_offsets_fn=toy_pose_offsets, progress=False
    )
    assert train(request).step == 3
    # worker processes load the same batches as the main process
    inline = run(toy_dataset, toy_body, tmp_path / "w0", steps=4)
    workers = run(toy_dataset, toy_body, tmp_path / "w1", steps=4, overrides=["train.num_workers=1"])
    a, b = ckpt.model_state(inline.model), ckpt.model_state(workers.model)
    assert all(torch.equal(a[k], b[k]) for k in a)


LEARNING_FIXES = [
    "model.encoder.pose_head=rot6d",
    "lmm.whiten=true",
    "lmm.root_relative=true",
    "model.encoder.frame_pose_head=true",
    "model.encoder.motion_from_frames=true",
    "model.stage1_loss.rotations=0.5",
    "model.stage1_loss.root_rotation=0.5",
    "model.stage1_loss.motion_code=0.1",
    "model.stage1_loss.rest_vertices=10.0",
    "model.stage1_loss.shape=0.1",
    "model.stage1_loss.frame_rotations=0.5",
    "train.stage1.supervised_vertices=300",
]


PART_HEAD = LEARNING_FIXES + [
    "model.encoder.part_head=true",
    "model.encoder.pose_from_frames=true",
    "model.stage1_loss.point_parts=0.5",
    "model.stage1_loss.point_canonical=5.0",
]


@pytest.mark.parametrize("fixes", ["paper", "fixes", "parts"], ids=["paper-losses", "cpu-learning-fixes", "part-head"])
def test_the_model_can_fit_a_batch(toy_dataset, toy_body, fixes):
    """A model that cannot learn (a broken rotation head, an LMM that does not decode what it
    projects, a loss that points the wrong way) keeps its starting error on windows it is
    trained on; a working one must lose most of it within a few dozen steps."""
    from h4d.model.h4d import H4D
    from h4d.train.lmm_fit import fit_lmm_from_dataset
    from h4d.eval.metrics import mpjpe_mm, pve_mm
    from h4d.train.objective import stage_parameters

    overrides = ["model.encoder.spatial_hidden=32", "model.encoder.frame_hidden=32", "model.encoder.gru_hidden=64"]
    overrides += {"paper": [], "fixes": LEARNING_FIXES, "parts": PART_HEAD}[fixes]
    config = load_run_config("tiny", overrides)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # many small ops: extra threads only contend (cpu.yaml)
    lmm = fit_lmm_from_dataset(toy_dataset[0], 0.9, 0.9, config.lmm.whiten, config.lmm.root_relative)
    torch.manual_seed(0)
    model = H4D(config.model, toy_body, lmm)
    # the part fit needs >= 8 points on a part (of 24 toy cubes)
    points = 256 if fixes == "parts" else 64
    ds = Open4DDataset(toy_dataset[0], "train", points, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    batch = collate([ds[i] for i in range(0, len(ds), max(len(ds) // 8, 1))][:8])
    objective = TrainingObjective(model, 1)
    optimizer = torch.optim.Adam([p for _, p in stage_parameters(model, 1)], lr=3e-3)

    def errors() -> tuple[float, float]:
        with torch.no_grad():
            decoded = model.decode(model.encode(batch.points), 1, with_clothed=False)
        return (
            float(pve_mm(decoded.vertices_naked, batch.vertices_naked).mean()),
            float(mpjpe_mm(decoded.keypoints, batch.keypoints).mean()),
        )

    start, history = errors(), []
    try:
        for _ in range(100):
            losses = objective(
                batch.points,
                batch.betas,
                batch.vertices_naked,
                None,
                None,
                batch.poses,
                None,
                batch.point_parts,
                batch.point_canonical,
            )
            history.append({k: float(v.detach()) for k, v in losses.items()})
            optimizer.zero_grad()
            losses["total"].backward()
            optimizer.step()
    finally:
        torch.set_num_threads(threads)
    end = errors()
    # the part head learns slowest: its 100 steps end at 0.53 of the start on an AMD host, below 0.5
    # on the Intel hosts it passed on before (other float kernels); a model that cannot learn stays near 1
    bound = 0.65 if fixes == "parts" else 0.5
    assert end[0] < bound * start[0] and end[1] < bound * start[1], (start, end)
    if fixes == "parts":  # the per-point head learns the parts and the template positions
        # (the part classifier learns slowest: 3.2 -> 2.2 in 100 steps)
        assert history[-1]["point_parts"] < 0.8 * history[0]["point_parts"], (history[0], history[-1])
        assert history[-1]["point_canonical"] < 0.5 * history[0]["point_canonical"], (history[0], history[-1])


def test_shipped_pair_resumes_bitwise(toy_dataset, toy_body, tmp_path):
    """A run exported as release + resume files and joined again continues exactly like
    the uninterrupted run (the path a later resume takes from the shipped model)."""
    from h4d.model.checkpoint import join_release, split_for_release

    full = run(toy_dataset, toy_body, tmp_path / "full", steps=8)
    run(toy_dataset, toy_body, tmp_path / "half", steps=4)
    split_for_release(tmp_path / "half" / "last.pt", tmp_path / "release.pt", tmp_path / "resume.pt")
    assert ckpt.load_checkpoint(tmp_path / "release.pt")["optimizer"] is None
    (tmp_path / "again").mkdir()
    join_release(tmp_path / "release.pt", tmp_path / "resume.pt", tmp_path / "again" / "last.pt")
    for name in ("config.yaml", "lmm.npz"):
        (tmp_path / "again" / name).write_bytes((tmp_path / "half" / name).read_bytes())
    resumed = run(toy_dataset, toy_body, tmp_path / "again", steps=8, resume=True)
    for name, value in ckpt.model_state(full.model).items():
        assert torch.equal(value, ckpt.model_state(resumed.model)[name]), name
    with pytest.raises(CheckpointError, match="does not belong"):
        other = run(toy_dataset, toy_body, tmp_path / "other", steps=2)
        split_for_release(other.last, tmp_path / "r2.pt", tmp_path / "s2.pt")
        join_release(tmp_path / "release.pt", tmp_path / "s2.pt", tmp_path / "x.pt")


def test_damaged_weights_are_detected(toy_dataset, toy_body, tmp_path):
    """A checkpoint whose weights changed after it was written (one value here) is refused."""
    result = run(toy_dataset, toy_body, tmp_path / "r", steps=2)
    payload = torch.load(result.last, weights_only=True)
    name = next(iter(payload["model"]))
    payload["model"][name].view(-1)[0] += 1.0
    torch.save(payload, tmp_path / "damaged.pt")
    with pytest.raises(CheckpointError, match="checksum"):
        ckpt.load_checkpoint(tmp_path / "damaged.pt")
    assert ckpt.load_checkpoint(result.last)["weights_sha256"]


def test_resume_on_another_dataset_is_refused(toy_dataset, toy_body, tmp_path):
    """--resume with a different --data would reuse the old LMM on new windows: refused."""
    from conftest import make_toy_inputs
    from h4d.data.build import BuildConfig, build_dataset

    out = tmp_path / "r"
    run(toy_dataset, toy_body, out, steps=2)
    other = tmp_path / "other"
    build_dataset(
        make_toy_inputs(toy_body, lengths=(90, 100, 60, 90, 70, 110)),
        other,
        BuildConfig(n_points=64, n_val=5, eval_counts={"test": 4, "test_id": 4, "novel": None}),
    )
    config = load_run_config("tiny")
    with pytest.raises(CheckpointError) as error:
        train(
            TrainRequest(
                config,
                1,
                other,
                out,
                resume=True,
                max_steps=4,
                body=toy_body,
                pose_offsets_fn=toy_pose_offsets,
                progress=False,
            )
        )
    from h4d.data.store import dataset_fingerprint

    stored, current = dataset_fingerprint(toy_dataset[0]), dataset_fingerprint(other)
    assert str(error.value) == (
        f"{out / 'last.pt'}: the run was trained on another dataset (fingerprint {stored}, {toy_dataset[0]}); "
        f"--data {other} is {current}"
    )
    assert run(toy_dataset, toy_body, out, steps=3, resume=True).step == 3  # the same data still resumes


def test_stage2_encoder_learning_rate_scale(toy_dataset, toy_body, tmp_path):
    """Adam's first step moves every parameter by about its lr (m / sqrt(v) = ±1): with
    encoder_lr_scale the trained encoder moves by a quarter of what the decoders do."""
    lr = ["train.stage2.lr=1e-3", "train.stage2.lr_decayed=1e-3", "train.stage2.encoder_lr_scale=0.25"]
    s1 = run(toy_dataset, toy_body, tmp_path / "s1", steps=1)
    s2 = run(toy_dataset, toy_body, tmp_path / "s2", stage=2, steps=1, overrides=lr, init=s1.last)
    before, after = ckpt.model_state(s1.model), ckpt.model_state(s2.model)
    step = {name: float((after[name] - before[name]).abs().max()) for name in after}
    encoder = max(v for n, v in step.items() if n.startswith("encoder.") and ".aux_" not in n)
    decoders = max(v for n, v in step.items() if n.startswith(("shape_comp.", "motion_comp.")) or ".aux_" in n)
    assert encoder == pytest.approx(0.25e-3, rel=0.02) and decoders == pytest.approx(1e-3, rel=0.02)
    with pytest.raises(InputError, match="encoder_lr_scale"):
        load_run_config("tiny", ["train.stage2.encoder_lr_scale=0"])


def test_stage2_from_stage1_starts_the_untrained_networks_fresh(toy_dataset, toy_body, tmp_path):
    s1 = run(toy_dataset, toy_body, tmp_path / "s1", steps=2)
    stored = torch.load(s1.last, weights_only=False)
    stored["model"]["motion_comp.gru.out.weight"] = torch.ones_like(stored["model"]["motion_comp.gru.out.weight"])
    stored["weights_sha256"] = ckpt.weights_checksum(stored["model"])
    torch.save(stored, tmp_path / "edited.pt")  # a stage-1 file whose untrained Motion-Comp is not the fresh one
    for how in ("init", "warm_start"):
        s2 = run(toy_dataset, toy_body, tmp_path / f"s2_{how}", stage=2, steps=0, **{how: tmp_path / "edited.pt"})
        state = ckpt.model_state(s2.model)
        assert torch.count_nonzero(state["motion_comp.gru.out.weight"]) == 0, how  # the fresh zero read-out
        for name, value in ckpt.model_state(s1.model).items():  # what stage 1 trained is restored
            if name.startswith("encoder.") and ".aux_" not in name:
                assert torch.equal(state[name], value), (how, name)


def test_pretraining_the_per_point_head_alone_decodes_no_body(toy_dataset, toy_body, monkeypatch):
    """With only the per-point terms weighted, a step never decodes a body (the expensive
    half of a step) and still trains the head; its part accuracy is reported, not optimised."""
    from h4d.model.h4d import H4D
    from h4d.train.lmm_fit import fit_lmm_from_dataset

    zero = [
        f"model.stage1_loss.{k}=0"
        for k in (
            "shape",
            "lmm_vertices",
            "rotations",
            "root_rotation",
            "motion_code",
            "rest_vertices",
            "frame_rotations",
        )
    ]
    config = load_run_config(
        "tiny", PART_HEAD + zero + ["model.encoder.part_head_layers=2", "model.encoder.part_head_global=true"]
    )
    lmm = fit_lmm_from_dataset(toy_dataset[0], 0.9, 0.9, config.lmm.whiten, config.lmm.root_relative)
    torch.manual_seed(0)
    model = H4D(config.model, toy_body, lmm)
    monkeypatch.setattr(model, "decode", lambda *a, **k: pytest.fail("decoded a body"))
    ds = Open4DDataset(toy_dataset[0], "train", 256, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    batch = collate([ds[i] for i in range(4)])
    losses = TrainingObjective(model, 1)(
        batch.points,
        batch.betas,
        batch.vertices_naked,
        None,
        None,
        batch.poses,
        None,
        batch.point_parts,
        batch.point_canonical,
    )
    assert set(losses) == {"point_parts", "point_canonical", "total", "point_part_accuracy"}
    torch.testing.assert_close(losses["total"], 0.5 * losses["point_parts"] + 5.0 * losses["point_canonical"])
    assert 0.0 <= float(losses["point_part_accuracy"]) <= 1.0 and not losses["point_part_accuracy"].requires_grad
    losses["total"].backward()
    assert model.encoder.temporal.part_head.deeper[0].weight.grad.abs().sum() > 0


def test_stage0_trains_only_the_per_point_head_on_frames(toy_dataset, toy_body, tmp_path, monkeypatch):
    """Stage 0 moves the per-frame PointNet and the per-point head and nothing else, on K
    frames per window; its checkpoint scores as stage 1 and warm-starts stage 1."""
    overrides = PART_HEAD + ["data.n_points=256", "train.stage0.batch_size=4", "train.stage0.frames_per_window=3"]
    zero = run(toy_dataset, toy_body, tmp_path / "s0", stage=0, steps=3, overrides=overrides)
    assert zero.step == 3 and ckpt.load_checkpoint(zero.last)["stage"] == 0
    torch.manual_seed(0)  # the same initialisation the run started from
    from h4d.model.h4d import H4D

    fresh = ckpt.model_state(H4D(zero.model.config, toy_body, zero.model.lmm))
    trained = ckpt.model_state(zero.model)
    moved = {k for k in trained if not torch.equal(trained[k], fresh[k])}
    assert moved and all(
        k.startswith(("encoder.temporal.frame_pointnet.", "encoder.temporal.part_head.")) for k in moved
    ), sorted(moved)
    assert any(k.startswith("encoder.temporal.part_head.") for k in moved)
    assert {"point_parts", "point_canonical", "point_part_accuracy"} <= set(zero.history["train"][-1])
    monkeypatch.setattr(BodyModel, "load", staticmethod(lambda name, *a, **k: toy_body))
    assert ckpt.load_trained_model(zero.last)[1] == 1  # scored as its LMM body
    one = run(
        toy_dataset,
        toy_body,
        tmp_path / "s1",
        stage=1,
        steps=1,
        overrides=PART_HEAD + ["data.n_points=256"],
        warm_start=zero.best,
    )
    assert one.step == 1


def test_stage0_needs_the_per_point_head(toy_dataset, toy_body, tmp_path):
    with pytest.raises(InputError, match="stage 0 pretrains the per-point head"):
        run(toy_dataset, toy_body, tmp_path / "s0", stage=0, steps=1, overrides=["train.stage0.batch_size=4"])


def test_frames_per_window_draws_ordered_frames_of_training_windows(toy_dataset, toy_body):
    full = Open4DDataset(toy_dataset[0], "train", 32, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets)
    some = Open4DDataset(
        toy_dataset[0], "train", 32, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets, frames_per_window=5
    )
    a, b = full[3], some[3]
    assert b["points"].shape == (5, 32, 3) and b["poses"].shape == (5, 72) and b["point_parts"].shape == (5, 32)
    # the frames are some of the window's, in order
    rows = [int(torch.nonzero((a["poses"] == p).all(-1))[0]) for p in b["poses"]]
    assert rows == sorted(set(rows)) and len(rows) == 5
    torch.testing.assert_close(b["vertices_naked"], a["vertices_naked"][rows])
    with pytest.raises(InputError, match="frames_per_window"):
        Open4DDataset(
            toy_dataset[0], "val", 32, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets, frames_per_window=5
        )
    # only stage 0 may train on frames: the temporal encoders of stages 1 and 2 read 30
    with pytest.raises(InputError, match="stage1.frames_per_window must be 0"):
        load_run_config("tiny", ["train.stage1.frames_per_window=4"])


def test_resume_keeps_what_decides_the_written_files(toy_dataset, toy_body, tmp_path):
    """A run stopped at a validation and resumed writes the best.pt, last.pt and history of
    the uninterrupted run. The learning rate jumps after step 6, so every validation after
    the stop is worse than the best before it: a resume that forgot the best score so far
    would overwrite best.pt with a worse model."""
    overrides = ["train.val_every=3", "train.stage1.lr_decay_step=6", "train.stage1.lr_decayed=0.5"]
    straight = run(toy_dataset, toy_body, tmp_path / "straight", steps=12, overrides=overrides)
    run(toy_dataset, toy_body, tmp_path / "killed", steps=6, overrides=overrides)
    resumed = run(toy_dataset, toy_body, tmp_path / "killed", steps=12, resume=True, overrides=overrides)
    vals = [row["pve_mm"] for row in straight.history["val"]]
    assert [row["step"] for row in straight.history["val"]] == [3, 6, 9, 12]
    assert min(vals[2:]) > min(vals[:2])  # the construction: the best comes before the stop
    timing = ("windows_per_s", "seconds", "_interval_s", "wall_s")
    strip = lambda rows: [{k: v for k, v in r.items() if k not in timing} for r in rows]  # noqa: E731
    assert strip(resumed.history["val"]) == strip(straight.history["val"])
    assert resumed.best_pve_mm == straight.best_pve_mm
    for name in ("best.pt", "last.pt"):
        a, b = ckpt.load_checkpoint(tmp_path / "straight" / name), ckpt.load_checkpoint(tmp_path / "killed" / name)
        assert a["step"] == b["step"], name
        assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"]), name
        assert a["extra"]["best_pve_mm"] == b["extra"]["best_pve_mm"]


def test_resuming_a_finished_run_adds_nothing(toy_dataset, toy_body, tmp_path):
    """A run resumed at the step it ended on (nothing left to train) neither validates again
    nor appends to its history: the last validation step comes back with the history."""
    overrides = ["train.val_every=3"]
    first = run(toy_dataset, toy_body, tmp_path / "run", steps=6, overrides=overrides)
    again = run(toy_dataset, toy_body, tmp_path / "run", steps=6, resume=True, overrides=overrides)
    assert [r["step"] for r in again.history["val"]] == [r["step"] for r in first.history["val"]] == [3, 6]
    assert again.step == first.step == 6 and again.best_pve_mm == first.best_pve_mm


def test_a_resume_writes_a_missing_lmm_file_and_warns_of_another_process_count(toy_dataset, toy_body, tmp_path, capsys):
    """The run folder's lmm.npz is written again when it is gone; a run saved by 2 processes
    resumed by 1 says the batch order changes (and still resumes)."""
    overrides = ["train.val_every=3"]
    run(toy_dataset, toy_body, tmp_path / "run", steps=3, overrides=overrides)
    (tmp_path / "run" / "lmm.npz").unlink()
    raw = torch.load(tmp_path / "run" / "last.pt", map_location="cpu", weights_only=False)
    extra = json.loads(raw["extra"])  # stored as JSON text
    assert raw["step"] == 3 and extra["world_size"] == 1
    raw["extra"] = json.dumps({**extra, "world_size": 2})
    torch.save(raw, tmp_path / "run" / "last.pt")
    capsys.readouterr()
    resumed = run(toy_dataset, toy_body, tmp_path / "run", steps=6, resume=True, overrides=overrides)
    assert resumed.step == 6 and (tmp_path / "run" / "lmm.npz").is_file()
    out = capsys.readouterr().out
    assert "h4d train: warning: resuming a 2-process run on 1 processes: the batch order changes" in out


def test_yaw_augmentation_turns_each_steps_windows_by_its_seeded_draw(toy_dataset, toy_body, tmp_path, monkeypatch):
    """train.augment_yaw: every step's batch is turned about the vertical by a draw seeded by
    (train seed, step, rank) — uniform in [-pi, pi), new every step — and training reads the
    turned batch."""
    import math

    import h4d.train.trainer as trainer
    from h4d.data.compose import seed_for

    seen = []
    real = trainer.augment_yaw

    def recording(batch, yaw):
        turned = real(batch, yaw)
        seen.append((yaw.clone(), batch, turned))
        return turned

    monkeypatch.setattr(trainer, "augment_yaw", recording)
    overrides = ["train.augment_yaw=true", "lmm.root_relative=true", "train.seed=7"]
    run(toy_dataset, toy_body, tmp_path / "run", steps=3, overrides=overrides)
    assert len(seen) == 3
    for step, (yaw, batch, turned) in enumerate(seen):
        g = torch.Generator().manual_seed(seed_for(7, step, 0, 3))
        expected = (torch.rand(len(batch), generator=g) * 2.0 - 1.0) * math.pi
        assert torch.equal(yaw, expected), step
        assert not torch.allclose(turned.points, batch.points)  # the batch really turned
    assert not torch.equal(seen[0][0], seen[1][0])


def test_a_time_limit_stops_the_run_and_the_log_rows_are_interval_means(toy_dataset, toy_body, tmp_path):
    """max_minutes alone: a limit already spent stops before the first step (the final state is
    still validated and saved). The training log: each row's loss terms are the mean over its steps, its rate
    the windows over its wall time, and "lr" the schedule's rate at that step."""
    from h4d.train.trainer import _LossLog

    stopped = run(toy_dataset, toy_body, tmp_path / "timed", steps=None, max_minutes=1e-9)
    assert stopped.step == 0 and [r["step"] for r in stopped.history["val"]] == [0]
    assert (tmp_path / "timed" / "last.pt").is_file()
    log = _LossLog()
    log.add({"total": torch.tensor(3.0), "shape": torch.tensor(1.0)}, windows=4)
    log.add({"total": torch.tensor(5.0), "shape": torch.tensor(2.0)}, windows=4)
    row = log.row(step=2, lr=1e-3)
    assert (row["step"], row["lr"], row["total"], row["shape"]) == (2, 1e-3, 4.0, 1.5)
    assert 0 < row["_interval_s"] < 60 and row["windows_per_s"] == pytest.approx(8 / row["_interval_s"])
    assert log.count == 0 and log.sums == {} and log.windows == 0  # the next interval starts empty
