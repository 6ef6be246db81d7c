"""Stage-wise H4D training (REFERENCE.md "Training"): one call trains one stage.

    result = train(TrainRequest(config, stage=1, data_root=..., out_dir=...))

Run folder: config.yaml (resolved), lmm.npz, last.pt, best.pt (lowest validation PVE),
history.json, curves.png, tb/ (TensorBoard). Under torchrun every process trains on its
own shard (DistributedSampler order, DDP gradient averaging); rank 0 validates and writes.
`batch_size` is per process.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

from h4d.config import from_dict, save_yaml, to_dict
from h4d.data.compose import seed_for
from h4d.data.store import dataset_fingerprint
from h4d.errors import CheckpointError, H4DError, InputError
from h4d.io import write_text_atomic
from h4d.model.h4d import H4D
from h4d.model.lmm import LinearMotionModel
from h4d.model import checkpoint as ckpt
from h4d.train.augment import augment_yaw
from h4d.train.batches import BatchPlan, iterate_batches
from h4d.train.config import RunConfig
from h4d.train.distributed import (
    DistInfo,
    any_true,
    barrier,
    cleanup,
    init_distributed,
    local_rank_from_env,
    pick_device,
)
from h4d.train.objective import TrainingObjective, stage_parameters, trained_in_stage1
from h4d.train.validate import validate


@dataclass
class TrainRequest:
    config: RunConfig
    stage: int
    data_root: Path
    out_dir: Path
    resume: bool = False
    init: Path | None = None  # stage-1 checkpoint that initialises stage 2
    warm_start: Path | None = None  # any checkpoint: copy the weights whose name and shape match
    lmm_path: Path | None = None  # a fitted LMM (default: fit on the dataset's training windows)
    # Stopping: total optimizer steps of the stage and/or minutes of this call; when both are
    # None, the config's train.stageN.max_steps / max_minutes (None there too: no limit).
    max_steps: int | None = None
    max_minutes: float | None = None
    body: torch.nn.Module | None = None  # default: BodyModel.load(config.body)
    pose_offsets_fn: object | None = None  # the dataset's pose term, when not the stored one
    hierarchy_cache: Path | None = None  # default: ~/.cache/h4d
    progress: bool = True


@dataclass
class TrainResult:
    step: int
    best_pve_mm: float
    last: Path
    best: Path
    history: dict = field(default_factory=dict)
    model: H4D | None = None  # the trained network (this process's replica)


def train(request: TrainRequest) -> TrainResult:
    """Train one stage as the request says (resume, init, budget); returns the result."""
    cfg = request.config
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    device = pick_device(cfg.train.device, local_rank_from_env())
    info = init_distributed(device)
    try:
        trainer = Trainer(request, device, info)
        trainer.setup()
        trainer.resume()
        return trainer.fit()
    finally:
        cleanup(info)


class Trainer:
    """One stage of H4D training, organised as nerfstudio's trainer: `setup` (body, LMM,
    network, optimizer, datasets, DDP, TensorBoard), `resume` (exact state of last.pt),
    `train_step` (one optimizer step on a batch), `validate` (metrics, best.pt, curves),
    `save` (a checkpoint), and `fit` (the loop under the stopping budget)."""

    def __init__(self, request: TrainRequest, device: torch.device, info: DistInfo):
        self.request, self.device, self.info = request, device, info
        self.cfg = request.config
        self.stage = request.stage
        self.stage_cfg = self.cfg.train.stage(self.stage)
        self.out = Path(request.out_dir)
        self.config_dict = to_dict(self.cfg)
        self.state = _LoopState(step=0, history={"train": [], "val": []}, best_pve=math.inf, last_val_step=-1)
        self.resume_payload: dict | None = None
        self.writer = None

    # ------------------------------------------------------------------ setup
    def setup(self) -> None:
        request, cfg, stage, info = self.request, self.cfg, self.stage, self.info
        body = request.body
        if body is None:
            from h4d.body.model import BodyModel

            body = BodyModel.load(cfg.body)
        self.body = body
        init_payload = None
        if request.resume:
            self.resume_payload = ckpt.load_checkpoint(self.out / "last.pt")
            ckpt.check_body(self.resume_payload, body)
            if self.resume_payload["stage"] != stage:
                raise CheckpointError(
                    f"{self.resume_payload['path']}: a stage-{self.resume_payload['stage']} "
                    f"checkpoint cannot resume stage {stage}"
                )
            changed = ckpt.check_config(_with_defaults(self.resume_payload), self.config_dict, schedule_may_change=True)
            if changed and info.is_main:
                print(f"h4d train: resuming with a changed learning-rate schedule ({', '.join(changed)})")
            stored = self.resume_payload["extra"].get("dataset", {}).get("fingerprint")
            current = dataset_fingerprint(request.data_root)
            if stored is not None and stored != current:
                raise CheckpointError(
                    f"{self.resume_payload['path']}: the run was trained on another dataset (fingerprint {stored}, "
                    f"{self.resume_payload['extra']['dataset'].get('root')}); --data {request.data_root} is {current}"
                )
        elif (self.out / "last.pt").exists():
            raise InputError(
                "the run folder already holds last.pt; pass --resume to continue it or choose a new --out", self.out
            )
        if request.init is not None:
            if stage != 2:
                raise InputError("--init initialises stage 2 from a stage-1 checkpoint", request.init)
            init_payload = ckpt.load_checkpoint(request.init)
            ckpt.check_body(init_payload, body)
            ckpt.check_config(_with_defaults(init_payload), self.config_dict, section="model")

        _check_dataset_body(Path(request.data_root), body, cfg.body)
        lmm = _motion_model(request, cfg, body, self.resume_payload or init_payload)
        torch.manual_seed(cfg.train.seed)
        cache = request.hierarchy_cache or Path.home() / ".cache" / "h4d"
        model = H4D(cfg.model, body, lmm, hierarchy_cache=cache)
        if init_payload is not None and self.resume_payload is None:
            fresh = _restore_trained(model, init_payload, lambda: ckpt.restore_model(init_payload, model))
            if fresh and info.is_main:
                print(
                    f"h4d train: {request.init} is a stage-1 checkpoint: the {len(fresh)} tensors of the networks "
                    "stage 1 does not train keep their initialisation"
                )
        if request.warm_start is not None and self.resume_payload is None:
            warm = ckpt.load_checkpoint(request.warm_start)
            ckpt.check_body(warm, body)
            restored: list = []
            fresh = _restore_trained(model, warm, lambda: restored.extend(ckpt.restore_matching(warm, model)))
            copied, kept = restored[0] - len(fresh), sorted(set(restored[1]) | set(fresh))
            if info.is_main:
                print(
                    f"h4d train: warm start from {request.warm_start}: {copied} tensors copied, {len(kept)} kept "
                    "their initialisation"
                    + (f" ({', '.join(kept[:6])}{' ...' if len(kept) > 6 else ''})" if kept else "")
                    + (" (a stage-1 checkpoint: the networks stage 1 does not train are not copied)" if fresh else "")
                )
        model.to(self.device)
        self.model = model
        self.named = stage_parameters(model, stage)
        trainable = {id(p) for _, p in self.named}
        for p in model.parameters():
            p.requires_grad_(id(p) in trainable)
        self.optimizer = torch.optim.Adam(
            _param_groups(self.named, self.stage_cfg.encoder_lr_scale if stage == 2 else 1.0),
            lr=self.stage_cfg.lr_at(0),
        )

        from h4d.data.dataset import Open4DDataset

        self.train_set = Open4DDataset(
            request.data_root,
            "train",
            cfg.data.n_points,
            cfg.data.seed,
            body=body,
            pose_offsets_fn=request.pose_offsets_fn,
            frames_per_window=self.stage_cfg.frames_per_window,
        )
        self.val_set = Open4DDataset(
            request.data_root,
            "val",
            cfg.data.n_points,
            cfg.data.seed,
            body=body,
            pose_offsets_fn=request.pose_offsets_fn,
        )
        self.plan = BatchPlan(len(self.train_set), self.stage_cfg.batch_size, info.world_size, info.rank, cfg.data.seed)
        if cfg.train.augment_yaw and model.lmm is not None and not model.lmm.root_relative:
            raise InputError(
                "train.augment_yaw needs a root-relative LMM (lmm.root_relative=true): world axis-angle "
                "deltas are not the same motion after a turn"
            )
        objective = TrainingObjective(model, stage)
        self.runner: torch.nn.Module = objective
        if info.enabled:
            self.runner = DistributedDataParallel(
                objective,
                device_ids=[self.device.index] if self.device.type == "cuda" else None,
                # the buffers (body, LMM) never change, and some are sparse, which DDP cannot
                # broadcast: forward_sync_buffers=False (torch's suggested replacement) still
                # broadcasts them once at start and fails ("No support for sparse tensors")
                broadcast_buffers=False,
            )
        self.meta = {"stage": stage, "body_name": getattr(body, "name", cfg.body), "config": self.config_dict}

    def resume(self) -> None:
        """Restore weights, optimizer, RNG, step and history from last.pt (when resuming)."""
        payload, state = self.resume_payload, self.state
        if payload is not None:
            ckpt.restore_model(payload, self.model)
            try:
                self.optimizer.load_state_dict(payload["optimizer"])
            except (ValueError, KeyError, RuntimeError, TypeError) as exc:
                raise CheckpointError(f"{payload['path']}: optimizer state does not fit ({exc})") from None
            ckpt.restore_rng(payload)
            state.step = int(payload["step"])
            extra = payload["extra"]
            state.history = extra.get("history", state.history)
            state.best_pve = float(extra.get("best_pve_mm", math.inf))
            state.last_val_step = _last_val_step(state.history)
            if extra.get("world_size", 1) != self.info.world_size:
                print(
                    f"h4d train: warning: resuming a {extra.get('world_size')}-process run on "
                    f"{self.info.world_size} processes: the batch order changes"
                )
        if self.info.is_main:
            self.out.mkdir(parents=True, exist_ok=True)
            save_yaml(self.out / "config.yaml", self.cfg)
            from torch.utils.tensorboard import SummaryWriter

            # last.pt of step s is written after step s's log row and validation: what a
            # stopped run logged past s is dropped from the display, step s itself kept
            self.writer = SummaryWriter(str(self.out / "tb"), purge_step=state.step + 1 if state.step else None)
            if self.model.lmm is not None and not (self.out / "lmm.npz").exists():
                self.model.lmm.save(self.out / "lmm.npz")  # every run folder holds the basis it was trained with

    # ------------------------------------------------------------------ one step
    def train_step(self, batch) -> dict[str, torch.Tensor]:
        """One optimizer step on `batch` (a Batch on the device) at the current step number."""
        cfg, state, info, device = self.cfg, self.state, self.info, self.device
        for group in self.optimizer.param_groups:
            group["lr"] = self.stage_cfg.lr_at(state.step) * group.get("lr_scale", 1.0)
        offset_frames = _offset_frames(
            self.stage,
            self.stage_cfg.offset_frames,
            cfg.model.num_frames,
            cfg.train.seed,
            state.step,
            info.rank,
            device,
        )
        seen = batch
        if cfg.train.augment_yaw:
            seen = augment_yaw(batch, _yaw_angles(len(batch), cfg.train.seed, state.step, info.rank, device))
        vertex_ids = _vertex_subset(
            self.stage_cfg.supervised_vertices, self.body.num_vertices, cfg.train.seed, state.step, info.rank, device
        )
        losses = self.runner(
            seen.points,
            seen.betas,
            seen.vertices_naked,
            seen.offsets if self.stage == 2 else None,
            offset_frames,
            seen.poses,
            vertex_ids,
            seen.point_parts,
            seen.point_canonical,
        )
        if not torch.isfinite(losses["total"]):
            raise H4DError(
                f"non-finite training loss at step {state.step}: "
                + ", ".join(f"{k}={v.item():.4g}" for k, v in losses.items())
            )
        self.optimizer.zero_grad(set_to_none=True)
        losses["total"].backward()
        if cfg.train.grad_clip:
            torch.nn.utils.clip_grad_norm_([p for _, p in self.named], cfg.train.grad_clip)
        self.optimizer.step()
        state.step += 1
        return losses

    # ------------------------------------------------------------------ validation and files
    def save(self, name: str) -> None:
        state = self.state
        extra = {
            "history": state.history,
            "best_pve_mm": state.best_pve,
            "world_size": self.info.world_size,
            "dataset": {
                "root": str(self.request.data_root),
                "train_windows": len(self.train_set),
                "fingerprint": dataset_fingerprint(self.request.data_root),
            },
        }
        ckpt.save_checkpoint(self.out / name, self.model, self.optimizer, step=state.step, extra=extra, **self.meta)

    def validate(self) -> dict[str, float]:
        """Score the validation slice, keep best.pt / last.pt, history and curves (main process)."""
        cfg, state = self.cfg, self.state
        metrics = validate(
            self.model,
            self.val_set,
            ckpt.decoded_stage(self.stage),
            cfg.train.val_windows,
            cfg.train.val_batch,
            self.stage_cfg.offset_frames,
            self.device,
        )
        state.history["val"].append({"step": state.step, **metrics})
        state.last_val_step = state.step
        for key, value in metrics.items():
            self.writer.add_scalar(f"val/{key}", value, state.step)
        improved = metrics["pve_mm"] < state.best_pve
        if improved:
            state.best_pve = metrics["pve_mm"]
            self.save("best.pt")
        self.save("last.pt")
        write_text_atomic(self.out / "history.json", _json(state.history))
        from h4d.train.curves import plot_training_curves

        plot_training_curves(state.history, self.out / "curves.png", f"H4D stage {self.stage} ({self.out.name})")
        tqdm.write(
            f"step {state.step}: val PVE {metrics['pve_mm']:.1f} mm, MPJPE {metrics['mpjpe_mm']:.1f} mm, "
            f"heading {metrics['heading_deg']:.1f} deg"
            + (f", offsets {metrics['offsets_mm']:.2f} mm" if "offsets_mm" in metrics else "")
            + (" (best)" if improved else "")
        )
        return metrics

    # ------------------------------------------------------------------ the loop
    def fit(self) -> TrainResult:
        request, cfg, state, info, device = self.request, self.cfg, self.state, self.info, self.device
        # an explicit --steps / --minutes replaces the config's budget as a whole
        max_steps, max_minutes = request.max_steps, request.max_minutes
        if max_steps is None and max_minutes is None:
            max_steps, max_minutes = self.stage_cfg.max_steps, self.stage_cfg.max_minutes
        start_time = time.perf_counter()
        bar = tqdm(
            total=max_steps,
            initial=state.step,
            desc=f"stage {self.stage}",
            unit="step",
            disable=not (request.progress and info.is_main),
            dynamic_ncols=True,
        )
        log = _LossLog()
        spb = self.stage_cfg.steps_per_batch
        self.model.train()
        try:
            stop = _should_stop(state.step, max_steps, start_time, max_minutes, info, device)
            batches = iterate_batches(self.train_set, self.plan, state.step // spb, cfg.train.num_workers)
            while not stop:
                batch_number, batch = next(batches)
                batch = batch.to(device, non_blocking=True)
                repeat = state.step - batch_number * spb  # > 0 only for the first batch after a resume
                for _ in range(repeat, spb):
                    losses = self.train_step(batch)
                    log.add(losses, len(batch) * info.world_size)
                    bar.update(1)
                    if state.step % cfg.train.log_every == 0 and info.is_main:
                        row = log.row(state.step, self.optimizer.param_groups[0]["lr"])
                        if max_steps is None and max_minutes is not None:
                            # a time budget: project the steps it allows so tqdm shows an ETA
                            left_s = _minutes_left(start_time, max_minutes) * 60.0
                            bar.total = state.step + int(cfg.train.log_every / row["_interval_s"] * left_s)
                            bar.refresh()
                        row.pop("_interval_s")
                        state.history["train"].append(row)
                        for key, value in row.items():
                            if key != "step":
                                self.writer.add_scalar(f"train/{key}", value, state.step)
                        bar.set_postfix(
                            loss=f"{row['total']:.4g}",
                            win_s=f"{row['windows_per_s']:.2f}",
                            **(
                                {"left_min": f"{_minutes_left(start_time, max_minutes):.1f}"}
                                if max_minutes is not None
                                else {}
                            ),
                        )
                    if state.step % cfg.train.val_every == 0:
                        if info.is_main:
                            self.validate()
                        barrier(info)
                    elif state.step % cfg.train.checkpoint_every == 0 and info.is_main:
                        self.save("last.pt")
                    stop = _should_stop(state.step, max_steps, start_time, max_minutes, info, device)
                    if stop:
                        break
            if info.is_main and state.last_val_step != state.step:
                self.validate()  # best.pt and last.pt always reflect the final step
            barrier(info)
        finally:
            bar.close()
            if self.writer is not None:
                self.writer.close()
        return TrainResult(
            step=state.step,
            best_pve_mm=state.best_pve,
            last=self.out / "last.pt",
            best=self.out / "best.pt",
            history=state.history,
            model=self.model,
        )


class _LossLog:
    """Running means of the loss terms and the windows/s rate over a logging interval."""

    def __init__(self):
        self._reset()

    def _reset(self) -> None:
        self.sums: dict[str, float] = {}
        self.count, self.windows, self.clock = 0, 0, time.perf_counter()

    def add(self, losses: dict[str, torch.Tensor], windows: int) -> None:
        for key, value in losses.items():
            self.sums[key] = self.sums.get(key, 0.0) + float(value.detach())
        self.count += 1
        self.windows += windows

    def row(self, step: int, lr: float) -> dict[str, float]:
        interval = max(time.perf_counter() - self.clock, 1e-9)
        row = {
            "step": step,
            "lr": lr,
            "windows_per_s": self.windows / interval,
            **{k: v / max(self.count, 1) for k, v in self.sums.items()},
            "_interval_s": interval,
        }
        self._reset()
        return row


@dataclass
class _LoopState:
    step: int
    history: dict
    best_pve: float
    last_val_step: int


def _motion_model(request: TrainRequest, cfg: RunConfig, body, payload: dict | None) -> LinearMotionModel | None:
    """The LMM: from the checkpoint being resumed or initialised from, a given file, or
    fitted on the dataset's training windows (every run folder gets a copy as lmm.npz)."""
    if not cfg.model.use_lmm:
        return None
    if payload is not None and payload["lmm"] is not None:
        lmm = ckpt.lmm_from_state(payload["lmm"], payload["path"])
        if request.lmm_path is not None:
            given = LinearMotionModel.load(request.lmm_path, body.fingerprint)
            if not torch.equal(given.components_body, lmm.components_body) or not torch.equal(
                given.components_rot, lmm.components_rot
            ):
                raise CheckpointError(f"{payload['path']}: its LMM differs from --lmm {request.lmm_path}")
        return lmm
    if request.lmm_path is not None:
        return LinearMotionModel.load(request.lmm_path, body.fingerprint)
    from h4d.train.lmm_fit import fit_lmm_from_dataset

    return fit_lmm_from_dataset(
        request.data_root, cfg.lmm.variance_rot, cfg.lmm.variance_body, cfg.lmm.whiten, cfg.lmm.root_relative
    )


def _check_dataset_body(root: Path, body, body_name: str) -> None:
    """Fail before any work when the dataset was built for another body."""
    from h4d.data import store

    manifest = store.load_manifest(root)
    built = manifest["body"]
    if built.get("fingerprint") != body.fingerprint:
        raise InputError(
            f"the dataset was built with body '{built.get('name')}' (fingerprint {str(built.get('fingerprint'))[:12]}), "
            f"the config's body '{body_name}' has fingerprint {body.fingerprint[:12]}; set body={built.get('name')} "
            "or rebuild the dataset",
            root / "manifest.json",
        )


def _restore_trained(model: H4D, payload: dict, restore) -> list[str]:
    """Run `restore()` (which copies `payload`'s weights into `model`); from a stage-1
    checkpoint, the networks stage 1 never updated (auxiliary encoder, Motion-Comp,
    Shape-Comp) then keep this model's initialisation instead of the stored one's (e.g.
    Motion-Comp's zero read-out, so stage 2 starts at stage 1's body). Returns their names."""
    if payload.get("stage") != 1:
        restore()
        return []
    fresh = {n: p.detach().clone() for n, p in model.named_parameters() if not trained_in_stage1(n)}
    restore()
    model.load_state_dict(fresh, strict=False)
    return sorted(fresh)


def _param_groups(named: list[tuple[str, torch.nn.Parameter]], encoder_lr_scale: float) -> list[dict]:
    """Adam's parameter groups: one, or with a scale other than 1 the decoders and the
    auxiliary encoder first (full lr; the group the logs report) and what stage 1 trained
    second (lr x scale, `lr_scale`; a group without one gets 1)."""
    if encoder_lr_scale == 1.0:
        return [{"params": [p for _, p in named]}]
    groups = (
        {"params": [p for n, p in named if not trained_in_stage1(n)]},  # lr_scale: 1 (its default)
        {"params": [p for n, p in named if trained_in_stage1(n)], "lr_scale": encoder_lr_scale},
    )
    return [g for g in groups if g["params"]]


def _offset_frames(
    stage: int, count: int, frames: int, seed: int, step: int, rank: int, device: torch.device
) -> torch.Tensor | None:
    """The frames whose offsets this step supervises: a fresh seeded draw per step and rank."""
    if stage != 2 or count <= 0 or count >= frames:
        return None
    generator = torch.Generator().manual_seed(seed_for(seed, step, rank, 2))
    return torch.randperm(frames, generator=generator)[:count].sort().values.to(device)


def _vertex_subset(
    count: int, num_vertices: int, seed: int, step: int, rank: int, device: torch.device
) -> torch.Tensor | None:
    """The vertices whose L1 this step supervises (None = all): a seeded draw per step and rank."""
    if count <= 0 or count >= num_vertices:
        return None
    generator = torch.Generator().manual_seed(seed_for(seed, step, rank, 4))
    return torch.randperm(num_vertices, generator=generator)[:count].sort().values.to(device)


def _yaw_angles(count: int, seed: int, step: int, rank: int, device: torch.device) -> torch.Tensor:
    """(count,) turns in [-pi, pi) for this step's windows: a seeded draw per step and rank."""
    generator = torch.Generator().manual_seed(seed_for(seed, step, rank, 3))
    return ((torch.rand(count, generator=generator) * 2.0 - 1.0) * math.pi).to(device)


def _minutes_left(start: float, max_minutes: float) -> float:
    return max(max_minutes - (time.perf_counter() - start) / 60.0, 0.0)


def _should_stop(
    step: int, max_steps: int | None, start: float, max_minutes: float | None, info: DistInfo, device: torch.device
) -> bool:
    local = (max_steps is not None and step >= max_steps) or (
        max_minutes is not None and _minutes_left(start, max_minutes) <= 0
    )
    return any_true(local, info, device)


def _last_val_step(history: dict) -> int:
    return history["val"][-1]["step"] if history.get("val") else -1


def _json(data) -> str:
    import json

    return json.dumps(data, indent=1)


def _with_defaults(payload: dict) -> dict:
    """The payload with its stored config read through today's RunConfig: a field added to
    the config since the checkpoint was written takes its default (which keeps the old
    behaviour) instead of counting as a difference."""
    try:
        config = to_dict(from_dict(RunConfig, payload["config"]))
    except H4DError:
        return payload  # an unreadable stored config: check_config reports the difference
    return {**payload, "config": config}
