"""The trainer's bookkeeping, each piece alone with the exact answer: what decides which files
a run writes, when it stops and what it logs. Written against the mutants that survived
test_train_loop (docs/notes/mutation.md); most runs here are 0–3 steps of the tiny config."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

import h4d.train.trainer as trainer
from conftest import toy_pose_offsets
from h4d.model import checkpoint as ckpt
from h4d.train.config import load_run_config
from h4d.train.trainer import TrainRequest, train
from test_train_loop import run  # the tiny config on the toy dataset, as the loop tests train


def rewrite_last(out: Path, edit) -> None:
    """Edit last.pt's raw payload (config and extra are stored as JSON text)."""
    raw = torch.load(out / "last.pt", map_location="cpu", weights_only=False)
    raw["config"], raw["extra"] = json.loads(raw["config"]), json.loads(raw["extra"])
    edit(raw)
    raw["config"], raw["extra"] = json.dumps(raw["config"]), json.dumps(raw["extra"])
    torch.save(raw, out / "last.pt")


class FakeClock:
    """time.perf_counter for the trainer module: returns the values it is given, in order."""

    def __init__(self, *values: float):
        self.values = list(values)

    def __call__(self) -> float:
        return self.values.pop(0) if len(self.values) > 1 else self.values[0]


def test_minutes_left_is_the_budget_minus_the_elapsed_minutes(monkeypatch):
    monkeypatch.setattr(trainer.time, "perf_counter", FakeClock(130.0))
    assert trainer._minutes_left(100.0, 2.0) == pytest.approx(1.5)  # 30 s of 2 min spent
    assert trainer._minutes_left(100.0, 0.25) == 0.0  # overspent: never negative


def test_a_log_row_divides_by_the_intervals_own_wall_time(monkeypatch):
    """A 0.25 s interval (faster than 1 window/s matters: the floor only guards a zero)."""
    monkeypatch.setattr(trainer.time, "perf_counter", FakeClock(10.0, 10.25, 11.0))
    log = trainer._LossLog()
    log.add({"total": torch.tensor(2.0)}, windows=8)
    row = log.row(step=1, lr=0.1)
    assert row["_interval_s"] == pytest.approx(0.25) and row["windows_per_s"] == pytest.approx(32.0)
    assert row["total"] == 2.0  # the mean of one step is that step's value
    assert log.clock == 11.0  # the next interval starts at the row


def test_a_resume_before_any_validation_still_validates_the_final_step(toy_dataset, toy_body, tmp_path):
    """last.pt of step 1 with no validation in its history (as a checkpoint_every save leaves
    it): resumed with nothing left to train, the run was never validated at its last step, so
    it validates and writes best.pt once. (Step 1: "no validation yet" must not read as a step.)"""
    overrides = ["train.val_every=1000"]
    out = tmp_path / "run"
    run(toy_dataset, toy_body, out, steps=1, overrides=overrides)
    rewrite_last(out, lambda raw: raw["extra"].update(history={"train": [], "val": []}, best_pve_mm=float("inf")))
    (out / "best.pt").unlink()
    resumed = run(toy_dataset, toy_body, out, steps=1, resume=True, overrides=overrides)
    assert [row["step"] for row in resumed.history["val"]] == [1]
    assert ckpt.load_checkpoint(out / "best.pt")["step"] == 1


def test_a_checkpoint_from_before_a_config_field_existed_resumes(toy_dataset, toy_body, tmp_path):
    """A stored config without a field added since (here train.augment_yaw) is read with that
    field's default, so it is no difference; a real difference is still one."""
    out = tmp_path / "run"
    run(toy_dataset, toy_body, out, steps=1)
    rewrite_last(out, lambda raw: raw["config"]["train"].pop("augment_yaw"))
    assert run(toy_dataset, toy_body, out, steps=2, resume=True).step == 2
    rewrite_last(out, lambda raw: raw["config"]["train"].update(seed=raw["config"]["train"]["seed"] + 1))
    with pytest.raises(ckpt.CheckpointError, match=r"differs from the current config in: train\.seed$"):
        run(toy_dataset, toy_body, out, steps=3, resume=True)


@pytest.mark.parametrize("stage", [1, 2])
def test_each_step_hands_the_objective_its_batch_and_its_seeded_subsets(
    toy_dataset, toy_body, tmp_path, monkeypatch, stage
):
    """What train_step passes to the objective, argument by argument: the batch's own tensors
    (offsets in stage 2 only), and this step's seeded draws of the supervised frames (stage 2)
    and vertices, new every step."""
    from h4d.data.compose import seed_for
    from h4d.train.objective import TrainingObjective

    calls, batches = [], []

    class Recording(TrainingObjective):
        def forward(self, *args):
            calls.append(args)
            return super().forward(*args)

    real_step = trainer.Trainer.train_step

    def step(self, batch):
        batches.append(batch)
        return real_step(self, batch)

    monkeypatch.setattr(trainer, "TrainingObjective", Recording)
    monkeypatch.setattr(trainer.Trainer, "train_step", step)
    vertices = toy_body.num_vertices // 3
    overrides = [f"train.stage{stage}.supervised_vertices={vertices}", "train.seed=5", "train.val_every=1000"]
    run(toy_dataset, toy_body, tmp_path / "run", stage=stage, steps=3, overrides=overrides)
    assert len(calls) == 3 and len(batches) == 3
    frames = load_run_config("tiny", []).model.num_frames
    for number, (args, batch) in enumerate(zip(calls, batches)):
        points, betas, naked, offsets, offset_frames, poses, vertex_ids, parts, canonical = args
        given = (points, betas, naked, poses, parts, canonical)
        stored = (
            batch.points,
            batch.betas,
            batch.vertices_naked,
            batch.poses,
            batch.point_parts,
            batch.point_canonical,
        )
        assert all(want is not None and got is want for got, want in zip(given, stored)), number
        draw = torch.Generator().manual_seed(seed_for(5, number, 0, 4))
        assert torch.equal(vertex_ids, torch.randperm(toy_body.num_vertices, generator=draw)[:vertices].sort().values)
        if stage == 1:
            assert offsets is None and offset_frames is None
        else:
            assert offsets is batch.offsets
            draw = torch.Generator().manual_seed(seed_for(5, number, 0, 2))
            assert torch.equal(offset_frames, torch.randperm(frames, generator=draw)[:4].sort().values)
    assert not torch.equal(calls[0][6], calls[1][6])  # a new draw every step


def test_grad_clip_bounds_the_norm_of_every_step_it_is_set_for(toy_dataset, toy_body, tmp_path, monkeypatch):
    """train.grad_clip: Adam sees the trained parameters' gradients scaled to that total norm
    (the unclipped norms are far above it); 0 leaves them as they are."""
    norms: list[float] = []

    class Recording(torch.optim.Adam):
        def step(self, closure=None):
            grads = [p.grad for group in self.param_groups for p in group["params"] if p.grad is not None]
            norms.append(float(torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))))
            return super().step(closure)

    monkeypatch.setattr(torch.optim, "Adam", Recording)
    run(toy_dataset, toy_body, tmp_path / "free", steps=2)
    free, norms[:] = list(norms), []
    run(toy_dataset, toy_body, tmp_path / "clipped", steps=2, overrides=["train.grad_clip=0.001"])
    assert len(free) == len(norms) == 2 and min(free) > 0.01
    assert norms == pytest.approx([0.001, 0.001], rel=1e-4)


def test_a_non_finite_loss_stops_the_run_naming_the_step_and_every_term(toy_dataset, toy_body, tmp_path, monkeypatch):
    from h4d.errors import H4DError
    from h4d.train.objective import TrainingObjective

    class Diverging(TrainingObjective):
        def forward(self, *args):
            losses = super().forward(*args)
            return {"total": losses["total"] * float("nan"), "shape": torch.tensor(0.25)}

    monkeypatch.setattr(trainer, "TrainingObjective", Diverging)
    with pytest.raises(H4DError) as error:
        run(toy_dataset, toy_body, tmp_path / "run", steps=2)
    assert str(error.value) == "non-finite training loss at step 0: total=nan, shape=0.25"


def test_what_a_stage2_start_from_stage1_and_a_warm_start_say(toy_dataset, toy_body, tmp_path, capsys):
    """The lines a user reads when a run starts from another file: how many tensors keep their
    initialisation, which, and why."""
    s1 = run(toy_dataset, toy_body, tmp_path / "s1", steps=1)
    names = sorted(ckpt.model_state(s1.model))
    untrained = [n for n in names if n.startswith(("motion_comp.", "shape_comp.")) or ".aux_" in n]
    capsys.readouterr()
    run(toy_dataset, toy_body, tmp_path / "init", stage=2, steps=0, init=s1.last)
    assert capsys.readouterr().out.splitlines()[0] == (
        f"h4d train: {s1.last} is a stage-1 checkpoint: the {len(untrained)} tensors of the networks "
        "stage 1 does not train keep their initialisation"
    )
    run(toy_dataset, toy_body, tmp_path / "warm1", stage=2, steps=0, warm_start=s1.last)
    shown = ", ".join(untrained[:6]) + (" ..." if len(untrained) > 6 else "")
    assert capsys.readouterr().out.splitlines()[0] == (
        f"h4d train: warm start from {s1.last}: {len(names) - len(untrained)} tensors copied, {len(untrained)} kept "
        f"their initialisation ({shown}) (a stage-1 checkpoint: the networks stage 1 does not train are not copied)"
    )
    s2 = run(toy_dataset, toy_body, tmp_path / "s2", stage=2, steps=0, init=s1.last)
    capsys.readouterr()
    run(toy_dataset, toy_body, tmp_path / "warm2", stage=2, steps=0, warm_start=s2.last)
    assert capsys.readouterr().out.splitlines()[0] == (
        f"h4d train: warm start from {s2.last}: {len(names)} tensors copied, 0 kept their initialisation"
    )
    run(toy_dataset, toy_body, tmp_path / "init2", stage=2, steps=0, init=s2.last)
    assert "h4d train:" not in capsys.readouterr().out  # a stage-2 file restores every tensor: nothing to say


def test_each_validation_prints_its_scores_and_marks_the_best(toy_dataset, toy_body, tmp_path, capsys):
    result = run(toy_dataset, toy_body, tmp_path / "s1", steps=2, overrides=["train.val_every=1"])
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("step ")]
    expected, best = [], float("inf")
    for row in result.history["val"]:
        improved, best = row["pve_mm"] < best, min(best, row["pve_mm"])
        expected.append(
            f"step {row['step']}: val PVE {row['pve_mm']:.1f} mm, MPJPE {row['mpjpe_mm']:.1f} mm, "
            f"heading {row['heading_deg']:.1f} deg" + (" (best)" if improved else "")
        )
    assert lines == expected and len(lines) == 2
    s2 = run(toy_dataset, toy_body, tmp_path / "s2", stage=2, steps=1, init=result.last)
    row = s2.history["val"][-1]
    assert capsys.readouterr().out.splitlines()[-1] == (
        f"step 1: val PVE {row['pve_mm']:.1f} mm, MPJPE {row['mpjpe_mm']:.1f} mm, heading {row['heading_deg']:.1f} deg"
        f", offsets {row['offsets_mm']:.2f} mm (best)"
    )


def scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(folder))
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


def test_tensorboard_holds_the_history_once_per_step_across_a_resume(toy_dataset, toy_body, tmp_path):
    """train/<term> per log row and val/<metric> per validation, at their steps, equal to
    history.json; a run resumed from an older last.pt (steps 3-4 trained twice) purges the
    abandoned steps, so each step has one value."""
    import shutil

    overrides = ["train.val_every=2", "train.log_every=1"]
    out = tmp_path / "run"
    run(toy_dataset, toy_body, out, steps=2, overrides=overrides)
    shutil.copy(out / "last.pt", tmp_path / "step2.pt")
    run(toy_dataset, toy_body, out, steps=4, resume=True, overrides=overrides)
    shutil.copy(tmp_path / "step2.pt", out / "last.pt")
    result = run(toy_dataset, toy_body, out, steps=4, resume=True, overrides=overrides)
    logged = scalars(out / "tb")
    history = result.history
    assert [row["step"] for row in history["train"]] == [1, 2, 3, 4]
    for key in ("total", "lr", "windows_per_s"):
        assert logged[f"train/{key}"] == [(row["step"], pytest.approx(row[key], rel=1e-6)) for row in history["train"]]
    assert "train/step" not in logged
    for key in ("pve_mm", "mpjpe_mm", "heading_deg"):
        assert logged[f"val/{key}"] == [(row["step"], pytest.approx(row[key], rel=1e-6)) for row in history["val"]]


class RecordingBar:
    """tqdm for the trainer module: keeps its arguments, updates, totals and postfixes."""

    made: list[RecordingBar] = []

    def __init__(self, **kwargs):
        self.kwargs, self.total, self.updates, self.totals, self.postfixes = kwargs, kwargs["total"], 0, [], []
        self.closed = False
        RecordingBar.made.append(self)

    def update(self, n):
        self.updates += n

    def refresh(self):
        self.totals.append(self.total)

    def set_postfix(self, **values):
        self.postfixes.append(values)

    def close(self):
        self.closed = True

    write = staticmethod(print)


def test_the_progress_bar_counts_the_stages_steps_from_a_resume(toy_dataset, toy_body, tmp_path, monkeypatch):
    monkeypatch.setattr(trainer, "tqdm", RecordingBar)
    RecordingBar.made = []
    out = tmp_path / "run"
    first = run(toy_dataset, toy_body, out, steps=2, overrides=["train.log_every=1"])
    run(toy_dataset, toy_body, out, steps=5, resume=True, overrides=["train.log_every=1"], progress=True)
    bars = RecordingBar.made
    expected = {"desc": "stage 1", "unit": "step", "dynamic_ncols": True}
    assert bars[0].kwargs == {"total": 2, "initial": 0, "disable": True, **expected}
    assert bars[1].kwargs == {"total": 5, "initial": 2, "disable": False, **expected}
    assert (bars[0].updates, bars[1].updates) == (2, 3) and all(bar.closed for bar in bars)
    rows = first.history["train"]
    assert bars[0].postfixes[:2] == [
        {"loss": f"{row['total']:.4g}", "win_s": f"{row['windows_per_s']:.2f}"} for row in rows
    ]


def test_a_time_budget_projects_the_bars_total_from_the_logged_rate(toy_dataset, toy_body, tmp_path, monkeypatch):
    """With minutes and no step budget the bar's total is the steps that the last log
    interval's rate allows in the time left, so tqdm shows an ETA; the postfix shows the
    minutes left. Here the time left is 1 min less 0.1 per step taken, so the run stops at 10."""
    monkeypatch.setattr(trainer, "tqdm", RecordingBar)
    RecordingBar.made, intervals = [], []

    def minutes_left(start, budget):
        assert isinstance(start, float) and budget == 1.0  # the run's start and its budget
        return max(1.0 - 0.1 * RecordingBar.made[-1].updates, 0.0)

    monkeypatch.setattr(trainer, "_minutes_left", minutes_left)
    real_row = trainer._LossLog.row

    def row(self, step, lr):
        values = real_row(self, step, lr)
        intervals.append(values["_interval_s"])
        return values

    monkeypatch.setattr(trainer._LossLog, "row", row)
    result = run(toy_dataset, toy_body, tmp_path / "run", steps=None, max_minutes=1.0, overrides=["train.log_every=2"])
    bar = RecordingBar.made[0]
    assert result.step == bar.updates == 10 and bar.kwargs["total"] is None
    left = [max(1.0 - 0.1 * step, 0.0) for step in (2, 4, 6, 8, 10)]
    assert bar.totals == [step + int(2 / dt * m * 60.0) for step, dt, m in zip((2, 4, 6, 8, 10), intervals, left)]
    assert [p["left_min"] for p in bar.postfixes] == [f"{m:.1f}" for m in left]
    RecordingBar.made = []
    run(toy_dataset, toy_body, tmp_path / "both", steps=4, max_minutes=1.0, overrides=["train.log_every=2"])
    assert RecordingBar.made[0].totals == []  # a step budget as well: its total stands


def test_the_motion_model_comes_from_the_resumed_file_a_given_file_or_the_dataset(toy_dataset, toy_body, tmp_path):
    """The LMM: fitted on the dataset by default; --lmm's file when given (for a new run, and
    checked against the checkpoint's on a resume); none with model.use_lmm=false."""
    a = run(toy_dataset, toy_body, tmp_path / "a", steps=1)
    b = run(toy_dataset, toy_body, tmp_path / "b", steps=1, overrides=["lmm.variance_body=0.5"])
    assert a.model.lmm.components_body.shape != b.model.lmm.components_body.shape
    given = run(toy_dataset, toy_body, tmp_path / "given", steps=1, lmm_path=tmp_path / "b" / "lmm.npz")
    assert torch.equal(given.model.lmm.components_body, b.model.lmm.components_body)
    assert torch.equal(given.model.lmm.components_rot, b.model.lmm.components_rot)
    same = run(toy_dataset, toy_body, tmp_path / "a", steps=2, resume=True, lmm_path=tmp_path / "a" / "lmm.npz")
    assert same.step == 2 and torch.equal(same.model.lmm.components_body, a.model.lmm.components_body)
    with pytest.raises(ckpt.CheckpointError) as error:
        run(toy_dataset, toy_body, tmp_path / "a", steps=3, resume=True, lmm_path=tmp_path / "b" / "lmm.npz")
    assert str(error.value) == f"{tmp_path / 'a' / 'last.pt'}: its LMM differs from --lmm {tmp_path / 'b' / 'lmm.npz'}"
    for flags in (("true", "false"), ("false", "true")):  # the config's LMM options reach the fit
        fitted = run(
            toy_dataset,
            toy_body,
            tmp_path / f"fit{flags}",
            steps=0,
            overrides=[f"lmm.whiten={flags[0]}", f"lmm.root_relative={flags[1]}"],
        ).model.lmm
        assert (fitted.whiten, fitted.root_relative) == (flags[0] == "true", flags[1] == "true")
    none = run(toy_dataset, toy_body, tmp_path / "none", steps=1, overrides=["model.use_lmm=false"])
    assert none.model.lmm is None and not (tmp_path / "none" / "lmm.npz").exists()


def test_a_dataset_built_for_another_body_is_refused_before_any_work(toy_dataset, toy_body, tmp_path):
    from conftest import make_toy_body_arrays
    from h4d.body.model import BodyModel
    from h4d.errors import InputError

    wide = BodyModel(make_toy_body_arrays(half=0.05), name="toy-wide")
    with pytest.raises(InputError) as error:
        run(toy_dataset, toy_body, tmp_path / "run", steps=1, body=wide)
    root = toy_dataset[0]
    built = json.loads((Path(root) / "manifest.json").read_text())["body"]
    assert str(error.value) == (
        f"{Path(root) / 'manifest.json'}: the dataset was built with body '{built['name']}' (fingerprint "
        f"{built['fingerprint'][:12]}), the config's body 'open-smpl-lite' has fingerprint {wide.fingerprint[:12]}; "
        f"set body={built['name']} or rebuild the dataset"
    )
    assert not (tmp_path / "run").exists()


def test_a_checkpoint_records_its_history_best_score_process_count_and_dataset(toy_dataset, toy_body, tmp_path):
    from h4d.data.dataset import Open4DDataset
    from h4d.data.store import dataset_fingerprint

    result = run(toy_dataset, toy_body, tmp_path / "run", steps=2, overrides=["train.val_every=1"])
    root = toy_dataset[0]
    train_windows = len(Open4DDataset(root, "train", 64, 0, body=toy_body, pose_offsets_fn=toy_pose_offsets))
    for name in ("last.pt", "best.pt"):
        payload = ckpt.load_checkpoint(tmp_path / "run" / name)
        assert set(payload["extra"]) == {"history", "best_pve_mm", "world_size", "dataset"}
        assert payload["extra"]["world_size"] == 1
        assert payload["extra"]["dataset"] == {
            "root": str(root),
            "train_windows": train_windows,
            "fingerprint": dataset_fingerprint(root),
        }
        assert (payload["stage"], payload["body"]["name"]) == (1, "toy")
    last = ckpt.load_checkpoint(tmp_path / "run" / "last.pt")
    assert last["extra"]["history"] == json.loads((tmp_path / "run" / "history.json").read_text())
    assert last["extra"]["best_pve_mm"] == result.best_pve_mm == min(r["pve_mm"] for r in result.history["val"])


def test_the_run_folder_holds_its_config_and_motion_model(toy_dataset, toy_body, tmp_path):
    """config.yaml reads back as the run's config (overrides included) and lmm.npz is the
    model's basis, so the folder alone says how its checkpoints were trained."""
    from h4d.config import to_dict
    from h4d.model.lmm import LinearMotionModel

    overrides = ["train.seed=3", "train.stage1.lr=2e-3"]
    result = run(toy_dataset, toy_body, tmp_path / "run", steps=1, overrides=overrides)
    written = load_run_config(tmp_path / "run" / "config.yaml")
    assert to_dict(written) == to_dict(load_run_config("tiny", overrides))
    saved = LinearMotionModel.load(tmp_path / "run" / "lmm.npz")
    assert torch.equal(saved.components_body, result.model.lmm.components_body.to(saved.components_body.dtype))


def test_the_supervised_frame_and_vertex_draws_at_their_boundaries():
    """Offsets are supervised on a subset of frames only in stage 2 and only for 0 < count <
    frames (0 or all: every frame, None); vertices likewise for 0 < count < vertices. One
    frame or vertex is a draw of one."""
    from h4d.data.compose import seed_for

    cpu = torch.device("cpu")
    for stage, count in ((1, 4), (0, 4), (2, 0), (2, 30), (2, 31)):
        assert trainer._offset_frames(stage, count, 30, 0, 0, 0, cpu) is None, (stage, count)
    for count in (1, 29):
        drawn = trainer._offset_frames(2, count, 30, 7, 3, 1, cpu)
        g = torch.Generator().manual_seed(seed_for(7, 3, 1, 2))
        assert torch.equal(drawn, torch.randperm(30, generator=g)[:count].sort().values)
    for count in (0, 100, 101):
        assert trainer._vertex_subset(count, 100, 0, 0, 0, cpu) is None, count
    for count in (1, 99):
        drawn = trainer._vertex_subset(count, 100, 7, 3, 1, cpu)
        g = torch.Generator().manual_seed(seed_for(7, 3, 1, 4))
        assert torch.equal(drawn, torch.randperm(100, generator=g)[:count].sort().values)


def test_the_start_up_refusals_and_notices_word_for_word(toy_dataset, toy_body, tmp_path, capsys):
    from h4d.errors import InputError

    out = tmp_path / "run"
    run(toy_dataset, toy_body, out, steps=1)
    with pytest.raises(InputError) as error:
        run(toy_dataset, toy_body, out, steps=2)
    assert (
        str(error.value)
        == f"{out}: the run folder already holds last.pt; pass --resume to continue it or choose a new --out"
    )
    with pytest.raises(InputError) as error:
        run(toy_dataset, toy_body, tmp_path / "init", stage=1, steps=1, init=out / "last.pt")
    assert str(error.value) == f"{out / 'last.pt'}: --init initialises stage 2 from a stage-1 checkpoint"
    with pytest.raises(ckpt.CheckpointError) as error:
        run(toy_dataset, toy_body, out, stage=2, steps=2, resume=True)
    assert str(error.value) == f"{out / 'last.pt'}: a stage-1 checkpoint cannot resume stage 2"
    with pytest.raises(InputError) as error:
        run(
            toy_dataset,
            toy_body,
            tmp_path / "yaw",
            steps=1,
            overrides=["train.augment_yaw=true", "lmm.root_relative=false"],
        )
    assert str(error.value) == (
        "train.augment_yaw needs a root-relative LMM (lmm.root_relative=true): world axis-angle "
        "deltas are not the same motion after a turn"
    )
    capsys.readouterr()
    run(
        toy_dataset,
        toy_body,
        out,
        steps=2,
        resume=True,
        overrides=["train.stage1.lr_decay_step=1", "train.stage1.lr=2e-3"],
    )
    assert capsys.readouterr().out.splitlines()[0] == (
        "h4d train: resuming with a changed learning-rate schedule (train.stage1.lr, train.stage1.lr_decay_step)"
    )
    run(
        toy_dataset,
        toy_body,
        out,
        steps=3,
        resume=True,
        overrides=["train.stage1.lr_decay_step=1", "train.stage1.lr=2e-3"],
    )
    assert "changed learning-rate schedule" not in capsys.readouterr().out  # the same schedule as the file's


def test_the_mesh_hierarchy_cache_defaults_to_the_users_cache_folder(toy_dataset, toy_body, tmp_path, monkeypatch):
    seen = []
    real = trainer.H4D

    def recording(*args, **kwargs):
        seen.append(kwargs["hierarchy_cache"])
        return real(*args, **kwargs)

    monkeypatch.setattr(trainer, "H4D", recording)
    run(toy_dataset, toy_body, tmp_path / "a", steps=0)
    run(toy_dataset, toy_body, tmp_path / "b", steps=0, hierarchy_cache=tmp_path / "cache")
    assert seen == [Path.home() / ".cache" / "h4d", tmp_path / "cache"]


def test_a_validation_that_only_equals_the_best_keeps_the_earlier_best(
    toy_dataset, toy_body, tmp_path, monkeypatch, capsys
):
    """With a learning rate of 1e-30 every validation scores the same: best.pt stays the first
    (a later model must be better, not as good, to replace it). Each validation redraws the
    curves of the whole history under the run's title."""
    import h4d.train.curves as curves

    plots = []
    monkeypatch.setattr(curves, "plot_training_curves", lambda history, path, title: plots.append((path, title)))
    zero = ["train.stage1.lr=1e-30", "train.stage1.lr_decayed=1e-30", "train.val_every=1"]
    result = run(toy_dataset, toy_body, tmp_path / "flat", steps=3, overrides=zero)
    assert len({row["pve_mm"] for row in result.history["val"]}) == 1 and len(result.history["val"]) == 3
    assert ckpt.load_checkpoint(tmp_path / "flat" / "best.pt")["step"] == 1
    assert plots == [(tmp_path / "flat" / "curves.png", "H4D stage 1 (flat)")] * 3
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("step ")]
    assert [line.rsplit(" deg", 1)[1] for line in lines] == [" (best)", "", ""]  # nothing after a non-best one


def test_a_checkpoint_without_history_or_best_score_resumes_from_scratch_bookkeeping(
    toy_dataset, toy_body, tmp_path, capsys
):
    """A last.pt whose extra lacks the history, the best score, the process count and the
    dataset record (an older writer) resumes with an empty history and no best yet (the next
    validation writes best.pt), as a one-process run, on the data it is given."""
    out = tmp_path / "run"
    run(toy_dataset, toy_body, out, steps=1, overrides=["train.val_every=1000"])
    rewrite_last(
        out, lambda raw: [raw["extra"].pop(key) for key in ("history", "best_pve_mm", "dataset", "world_size")]
    )
    (out / "best.pt").unlink()
    capsys.readouterr()
    resumed = run(toy_dataset, toy_body, out, steps=2, resume=True, overrides=["train.val_every=1000"])
    assert "warning" not in capsys.readouterr().out  # no process count recorded: a one-process run
    assert [row["step"] for row in resumed.history["val"]] == [2]
    assert [row["step"] for row in resumed.history["train"]] == [2]  # step 1's row went with the history
    assert ckpt.load_checkpoint(out / "best.pt")["step"] == 2


def test_an_optimizer_state_that_does_not_fit_is_named(toy_dataset, toy_body, tmp_path):
    out = tmp_path / "run"
    run(toy_dataset, toy_body, out, steps=1)

    def drop_a_parameter(raw):
        raw["optimizer"]["param_groups"][0]["params"] = raw["optimizer"]["param_groups"][0]["params"][:-1]

    rewrite_last(out, drop_a_parameter)
    with pytest.raises(ckpt.CheckpointError) as error:
        run(toy_dataset, toy_body, out, steps=2, resume=True)
    message = str(error.value)
    assert message.startswith(f"{out / 'last.pt'}: optimizer state does not fit (") and message.endswith(")")
    assert "parameter group" in message  # torch's own reason, kept


def test_a_run_folder_is_made_with_its_parents_and_its_motion_model_written_once(toy_dataset, toy_body, tmp_path):
    out = tmp_path / "runs" / "stage1" / "first"
    run(toy_dataset, toy_body, out, steps=1)
    written = (out / "lmm.npz").stat().st_mtime_ns
    run(toy_dataset, toy_body, out, steps=2, resume=True)
    assert (out / "lmm.npz").stat().st_mtime_ns == written  # a resume leaves the basis file alone


def test_last_pt_is_written_every_checkpoint_interval_between_validations(toy_dataset, toy_body, tmp_path, monkeypatch):
    saved = []
    real_save = trainer.Trainer.save

    def save(self, name):
        saved.append((name, self.state.step))
        return real_save(self, name)

    monkeypatch.setattr(trainer.Trainer, "save", save)
    result = run(
        toy_dataset, toy_body, tmp_path / "run", steps=5, overrides=["train.val_every=3", "train.checkpoint_every=2"]
    )
    # step 3 validates (which writes last.pt too), step 5 is the final validation
    improved = result.history["val"][1]["pve_mm"] < result.history["val"][0]["pve_mm"]
    assert saved == [("last.pt", 2), ("best.pt", 3), ("last.pt", 3), ("last.pt", 4)] + [("best.pt", 5)] * improved + [
        ("last.pt", 5)
    ]


def test_without_a_body_the_configs_body_is_loaded(toy_dataset, tmp_path):
    """No body in the request: the config's (open-smpl-lite) is loaded, and the toy dataset,
    built for another body, is refused naming the loaded body's fingerprint."""
    from h4d.body.model import BodyModel
    from h4d.errors import InputError

    config = load_run_config("tiny", [])
    request = TrainRequest(config, 1, toy_dataset[0], tmp_path / "run", max_steps=1, progress=False)
    with pytest.raises(InputError) as error:
        train(request)
    assert (
        f"the config's body 'open-smpl-lite' has fingerprint {BodyModel.load('open-smpl-lite').fingerprint[:12]};"
        in str(error.value)
    )


def test_the_datasets_and_batch_plan_are_made_with_the_configs_points_seed_body_and_frames(
    toy_dataset, toy_body, tmp_path, monkeypatch
):
    import h4d.data.dataset as dataset
    from test_train_loop import PART_HEAD

    made, made_sets = [], []

    class Recording(dataset.Open4DDataset):
        def __init__(self, root, split, n_points, seed, **kwargs):
            made.append((split, n_points, seed, kwargs))
            made_sets.append(self)
            super().__init__(root, split, n_points, seed, **kwargs)

    monkeypatch.setattr(dataset, "Open4DDataset", Recording)
    plans = []

    class RecordingPlan(trainer.BatchPlan):
        def __init__(self, *args):
            plans.append(args)
            super().__init__(*args)

    monkeypatch.setattr(trainer, "BatchPlan", RecordingPlan)
    overrides = PART_HEAD + ["data.n_points=256", "data.seed=3", "train.stage0.batch_size=4"]
    run(
        toy_dataset,
        toy_body,
        tmp_path / "s0",
        stage=0,
        steps=1,
        overrides=overrides + ["train.stage0.frames_per_window=3"],
    )
    common = {"body": toy_body, "pose_offsets_fn": toy_pose_offsets}
    assert made == [("train", 256, 3, {**common, "frames_per_window": 3}), ("val", 256, 3, common)]
    train_windows = len(made_sets[0])
    assert plans == [(train_windows, 4, 1, 0, 3)]  # windows, batch, processes, rank, seed


def test_the_encoder_learning_rate_scale_applies_to_stage_2_only(toy_dataset, toy_body, tmp_path, monkeypatch):
    """... and a scale of 1 keeps Adam's single parameter group, so the optimizer state of a
    run written so resumes."""
    groups = []
    real = trainer._param_groups
    monkeypatch.setattr(trainer, "_param_groups", lambda named, scale: groups.append(scale) or real(named, scale))
    run(toy_dataset, toy_body, tmp_path / "s1", steps=1, overrides=["train.stage1.encoder_lr_scale=0.25"])
    run(toy_dataset, toy_body, tmp_path / "s2", stage=2, steps=1, overrides=["train.stage2.encoder_lr_scale=0.5"])
    assert groups == [1.0, 0.5]
    for name, count in (("s1", 1), ("s2", 2)):
        assert len(ckpt.load_checkpoint(tmp_path / name / "last.pt")["optimizer"]["param_groups"]) == count, name


def test_the_parameter_groups_of_each_learning_rate_scale():
    """A scale of 1 is one group of every parameter; any other scale splits them: what stage 1
    trained gets the scale, the rest the default (no lr_scale: 1)."""
    named = [("decoder.w", torch.nn.Parameter(torch.zeros(1))), ("encoder.shape.w", torch.nn.Parameter(torch.ones(1)))]
    stage1 = [trainer.trained_in_stage1(n) for n, _ in named]
    assert stage1 == [False, True]
    (one,) = trainer._param_groups(named, 1.0)
    assert set(one) == {"params"} and [id(p) for p in one["params"]] == [id(p) for _, p in named]
    rest, scaled = trainer._param_groups(named, 2.0)
    assert rest["params"] == [named[0][1]] and rest.get("lr_scale", 1.0) == 1.0
    assert scaled["params"] == [named[1][1]] and scaled["lr_scale"] == 2.0
    assert [g["params"] for g in trainer._param_groups(named[:1], 0.5)] == [[named[0][1]]]  # no empty group


def test_the_tensorboard_writer_is_closed_when_the_run_ends(toy_dataset, toy_body, tmp_path, monkeypatch):
    import torch.utils.tensorboard as tb

    writers = []

    class Recording(tb.SummaryWriter):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            writers.append(self)

    monkeypatch.setattr(tb, "SummaryWriter", Recording)
    run(toy_dataset, toy_body, tmp_path / "run", steps=1)
    assert len(writers) == 1 and writers[0].all_writers is None  # SummaryWriter.close() clears it


@pytest.mark.parametrize("kept", [5, 6, 7])
def test_a_warm_start_lists_at_most_six_kept_tensors(toy_dataset, toy_body, tmp_path, capsys, monkeypatch, kept):
    s2 = run(toy_dataset, toy_body, tmp_path / "s2", stage=2, steps=0)
    names = [f"t{i}" for i in range(kept)]
    monkeypatch.setattr(trainer.ckpt, "restore_matching", lambda payload, model: (10, list(names)))
    capsys.readouterr()
    run(toy_dataset, toy_body, tmp_path / "warm", stage=2, steps=0, warm_start=s2.last)
    shown = ", ".join(names[:6]) + (" ..." if kept > 6 else "")
    assert capsys.readouterr().out.splitlines()[0] == (
        f"h4d train: warm start from {s2.last}: 10 tensors copied, {kept} kept their initialisation ({shown})"
    )


def test_an_lmm_of_another_body_or_a_malformed_stored_one_is_named(toy_dataset, toy_body, tmp_path):
    """--lmm fitted for another body is refused, for a new run and on a resume; a checkpoint
    whose stored LMM is malformed is named."""
    import numpy as np

    from h4d.errors import InputError

    out = tmp_path / "run"
    run(toy_dataset, toy_body, out, steps=1)
    arrays = dict(np.load(out / "lmm.npz"))
    meta = json.loads(str(arrays["metadata"]))
    meta["body_fingerprint"] = "f" * 64
    arrays["metadata"] = np.array(json.dumps(meta))
    other = tmp_path / "other.npz"
    np.savez(other, **arrays)
    for kwargs in ({"out": tmp_path / "new"}, {"out": out, "resume": True}):
        with pytest.raises(InputError) as error:
            run(toy_dataset, toy_body, kwargs.pop("out"), steps=2, lmm_path=other, **kwargs)
        assert str(error.value) == f"{other}: fitted for body {'f' * 64}, but the body model is {toy_body.fingerprint}"
    rewrite_last(out, lambda raw: raw["lmm"].pop("mean_rot"))
    with pytest.raises(ckpt.CheckpointError) as error:
        run(toy_dataset, toy_body, out, steps=2, resume=True)
    assert str(error.value).startswith(f"{out / 'last.pt'}: the stored linear motion model is malformed (")
