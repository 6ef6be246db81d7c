"""Training the per-frame landmark estimator from the frame cache (before stage 1).

    h4d landmarks train --cache CACHE --data DATASET --out runs/lm --steps 5000 [--resume]

Reads only the cache (no posing or sampling in the loop), validates on the dataset's fixed
`val` windows (all 30 frames), keeps `last.pt` (every validation) and `best.pt` (the best
validation landmark error so far), logs to TensorBoard and resumes exactly: the step,
the optimiser, the best score, the history and the random state are all in `last.pt`.
The learning rate is constant for the first `decay_from` fraction of the steps and then
falls on a cosine to `lr_final`: the voting network's error kept falling at a constant
rate, and most of the final gain came from the decay.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from h4d.data.frame_cache import FrameAugment, FrameCache
from h4d.errors import InputError
from h4d.io import atomic_path, own_version, written_by
from h4d.model.landmark_net import LandmarkNet, LandmarkNetConfig, landmark_loss

CHECKPOINT_KIND = "h4d-landmarks"
CHECKPOINT_VERSION = 1


@dataclass
class LandmarkTrainConfig:
    net: LandmarkNetConfig = field(default_factory=LandmarkNetConfig)
    augment: FrameAugment = field(default_factory=lambda: FrameAugment(yaw=True, scale=0.05, noise_m=0.003))
    steps: int = 3500
    batch_size: int = 32
    n_points: int = 1024
    # 3e-3 with the weight loss learnt about 2.5x faster per step than 1e-3 without it
    # (val joints 143 mm at step 375 against step ~1000; docs/notes/results-h4d-0.5.0.md)
    lr: float = 3e-3
    lr_final: float = 3e-5
    decay_from: float = 0.6  # fraction of the steps at the constant rate
    dense_weight: float = 1.0
    weight_loss: float = 1.0  # cross-entropy of the vote weights against the points near each landmark
    val_every: int = 250
    val_windows: int = 25  # first windows of the fixed val split (x 30 frames)
    # validate (and keep best.pt) on what one depth camera sees of each val frame: an
    # estimator for one-sided input is chosen on one-sided input, not on whole clouds
    val_one_view: bool = False
    seed: int = 0
    # an estimator checkpoint whose weights start this run (a new optimiser and schedule: a
    # warm restart, e.g. with new augmentations or a newly drawn cache); "" = random init
    init: str = ""

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1 or self.n_points < 1 or self.val_every < 1 or self.val_windows < 1:
            raise InputError("steps, batch_size, n_points, val_every and val_windows must be >= 1")
        if not (self.lr > 0 and self.lr_final > 0) or not 0.0 <= self.decay_from <= 1.0:
            raise InputError("learning rates must be positive and decay_from in [0, 1]")

    def lr_at(self, step: int) -> float:
        start = int(self.decay_from * self.steps)
        if step < start:
            return self.lr
        progress = min(1.0, (step - start) / max(1, self.steps - start))
        return self.lr_final + 0.5 * (self.lr - self.lr_final) * (1 + math.cos(math.pi * progress))


def landmark_payload(
    net: LandmarkNet, config: LandmarkTrainConfig, surface_ids: list[int], body: dict, **extra
) -> dict:
    return {
        "kind": CHECKPOINT_KIND,
        "version": CHECKPOINT_VERSION,
        "h4d_version": own_version(),
        "config": asdict(config),
        "num_landmarks": net.num_landmarks,
        "surface_landmark_ids": list(surface_ids),
        "body": body,
        "state": net.state_dict(),
        **extra,
    }


def stored_train_config(run: str | Path, steps: int | None = None) -> LandmarkTrainConfig:
    """The config a run folder's last.pt was trained with (`steps` replaced when given): what
    `--resume` continues."""
    from h4d.config import from_dict

    path = Path(run) / "last.pt"
    if not path.is_file():
        raise InputError("--resume: no last.pt to resume from", run)
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(payload, dict) or payload.get("kind") != CHECKPOINT_KIND:
        raise InputError("not an h4d landmark-estimator checkpoint", path)
    config = from_dict(LandmarkTrainConfig, payload["config"], source=path)
    if steps is not None:
        config.steps = int(steps)
    return config


def load_landmark_net(path: str | Path) -> tuple[LandmarkNet, dict]:
    """A landmark estimator checkpoint -> (network in eval mode, the payload)."""
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise InputError("no such landmark checkpoint", path) from None
    except Exception as error:  # noqa: BLE001 - a truncated or foreign file
        raise InputError(f"not a readable checkpoint ({type(error).__name__}: {error})", path) from None
    if not isinstance(payload, dict) or payload.get("kind") != CHECKPOINT_KIND:
        raise InputError("not an h4d landmark-estimator checkpoint", path)
    if payload.get("version") != CHECKPOINT_VERSION:
        raise InputError(
            f"landmark checkpoint version {payload.get('version')} ({written_by(payload)}); "
            f"this h4d ({own_version()}) reads version {CHECKPOINT_VERSION}",
            path,
        )
    for key in ("config", "num_landmarks", "surface_landmark_ids", "state"):
        if key not in payload:
            raise InputError(f"landmark checkpoint lacks '{key}'", path)
    net = LandmarkNet(LandmarkNetConfig(**payload["config"]["net"]), payload["num_landmarks"])
    state = {k: v.float() for k, v in payload["state"].items()}
    try:
        net.load_state_dict(state)
    except RuntimeError as error:
        raise InputError(f"weights do not fit the stored network: {error}", path) from None
    return net.eval(), payload


def val_frames(
    dataset_root: str | Path, windows: int, n_points: int | None, split: str = "val", **dataset_options
) -> tuple[torch.Tensor, torch.Tensor]:
    """The first `windows` windows of `split` as frames: points (W*30, n, 3) and landmarks
    (W*30, L, 3); the val split's points are drawn with its fixed seed, evaluation sets use
    their stored points. `dataset_options` go to Open4DDataset (body, pose_offsets_fn)."""
    from h4d.data.dataset import Open4DDataset
    from h4d.data.landmarks import landmarks, surface_landmark_ids

    dataset = Open4DDataset(dataset_root, split, n_points=n_points, **dataset_options)
    ids = surface_landmark_ids(dataset.body)
    points, marks = [], []
    for index in range(min(windows, len(dataset))):
        item = dataset[index]
        points.append(item["points"])
        marks.append(landmarks(item["keypoints"][:, :24], item["vertices_naked"], ids))
    return torch.cat(points), torch.cat(marks)


def one_view_frames(stored: torch.Tensor, n_points: int, source: str | Path) -> torch.Tensor:
    """stored (M, S, 3) frames -> (M, n_points, 3): n_points of what a seeded random viewpoint
    sees of each (`one_view_picks` with seed 0, the same frames on every call)."""
    from h4d.data.frame_cache import one_view_picks

    if stored.shape[1] < n_points:
        raise InputError(f"{stored.shape[1]} stored points per frame, {n_points} requested", source)
    g = torch.Generator().manual_seed(0)
    pick = torch.rand(stored.shape[:2], generator=g).argsort(dim=1)[:, :n_points].numpy()
    pick = one_view_picks(stored.numpy(), pick, 1.0, g)
    return stored[torch.arange(len(stored))[:, None], torch.from_numpy(pick)]


@torch.no_grad()
def predict_landmarks(net: LandmarkNet, points: torch.Tensor, chunk: int = 64) -> tuple[torch.Tensor, torch.Tensor]:
    """points (M, N, 3) -> landmarks (M, L, 3), spread (M, L), in chunks of frames."""
    out = [net(points[i : i + chunk]) for i in range(0, len(points), chunk)]
    return torch.cat([o.landmarks for o in out]), torch.cat([o.spread for o in out])


def joint_errors_mm(predicted: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
    """(M, L, 3) pair -> mean landmark error, and 24-joint pelvis-relative MPJPE, in mm."""
    joints_p = predicted[:, :24] - predicted[:, :1]
    joints_t = target[:, :24] - target[:, :1]
    return {
        "landmark_mm": float((predicted - target).norm(dim=-1).mean()) * 1000.0,
        "mpjpe24_mm": float((joints_p - joints_t).norm(dim=-1).mean()) * 1000.0,
    }


def train_landmarks(
    config: LandmarkTrainConfig,
    cache_root: str | Path,
    dataset_root: str | Path,
    out: str | Path,
    resume: bool = False,
    minutes: float | None = None,
    progress: bool = True,
    until: int | None = None,
    **dataset_options,
) -> dict:
    """Train (or resume) into `out`; returns the last validation and the best so far.
    `until` stops this invocation at that step (the schedule still spans `config.steps`);
    `dataset_options` go to Open4DDataset for the validation windows (body, pose_offsets_fn)."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    out = Path(out)
    cache = FrameCache(cache_root, body=dataset_options.get("body"))
    surface_ids = cache.meta["surface_landmark_ids"]
    torch.manual_seed(config.seed)  # the initialisation is part of the run
    net = LandmarkNet(config.net, cache.meta["landmarks"])
    optimiser = torch.optim.Adam(net.parameters(), lr=config.lr)
    step, best, history = 0, math.inf, []
    running: dict[str, float] = {}  # exponential averages of the training terms (logged)
    generator = torch.Generator().manual_seed(config.seed)
    order_rng = np.random.default_rng(config.seed)
    last_path, best_path = out / "last.pt", out / "best.pt"
    if resume:
        if not last_path.is_file():
            raise InputError("--resume: no last.pt to resume from", out)
        from h4d.config import from_dict

        payload = torch.load(last_path, map_location="cpu", weights_only=True)
        # through the dataclass: a run written before a field existed stored no value for it
        # and keeps that field's default
        stored = (
            asdict(from_dict(LandmarkTrainConfig, payload.get("config", {}), source=last_path))
            if payload.get("kind") == CHECKPOINT_KIND
            else None
        )
        if stored is None or {k: v for k, v in stored.items() if k != "steps"} != {
            k: v for k, v in asdict(config).items() if k != "steps"
        }:
            raise InputError(
                "--resume: last.pt was written with another config (only --steps may change; "
                "or train into a new --out)",
                last_path,
            )
        net.load_state_dict(payload["state"])
        optimiser.load_state_dict(payload["optimiser"])
        step, best, history = payload["step"], payload["best"], payload["history"]
        running = dict(payload["running"])
        generator.set_state(payload["generator"])
        order_rng.bit_generator.state = payload["order_rng"]
    elif last_path.exists():
        raise InputError("already holds a run (pass --resume to continue it, or another --out)", out)
    elif config.init:
        start, start_payload = load_landmark_net(config.init)
        if start.num_landmarks != net.num_landmarks:
            raise InputError(
                f"--init: {start.num_landmarks} landmarks, this run's cache has {net.num_landmarks}", config.init
            )
        if list(start_payload["surface_landmark_ids"]) != list(surface_ids):
            raise InputError("--init: its landmarks are other vertices than the cache's", config.init)
        if start.config == config.net:
            net.load_state_dict(start.state_dict())
        else:  # a wider network warm-started from a narrower one, computing its function at step 0
            try:
                net.load_state_dict(net.widened_state(start.state_dict(), start.config))
            except InputError as error:
                raise InputError(f"--init: {error}", config.init) from None
    out.mkdir(parents=True, exist_ok=True)
    if config.val_one_view:
        stored, val_marks = val_frames(dataset_root, config.val_windows, None, **dataset_options)
        val_points = one_view_frames(stored, config.n_points, dataset_root)
    else:
        val_points, val_marks = val_frames(dataset_root, config.val_windows, config.n_points, **dataset_options)
    writer = SummaryWriter(str(out / "tensorboard"), purge_step=step)
    body = cache.meta["body"]

    def save(path: Path, **extra) -> None:
        with atomic_path(path) as tmp:
            torch.save(landmark_payload(net, config, surface_ids, body, **extra), tmp)

    deadline = None if minutes is None else time.monotonic() + 60.0 * minutes
    bar = tqdm(total=config.steps, initial=step, desc="landmarks", unit="step", disable=not progress)
    started = time.monotonic()
    base_seconds = history[-1]["seconds"] if history else 0.0  # training time before this invocation
    frames_seen = step * config.batch_size
    stop = config.steps if until is None else min(config.steps, until)
    while step < stop and (deadline is None or time.monotonic() < deadline):
        net.train()
        for group in optimiser.param_groups:
            group["lr"] = config.lr_at(step)
        batch = cache.batch(
            order_rng.integers(0, len(cache), config.batch_size), config.n_points, generator, config.augment
        )
        votes = net(batch.points)
        loss, stats = landmark_loss(
            votes,
            batch.points,
            batch.landmarks,
            config.dense_weight,
            weight_loss=config.weight_loss,
            mask=batch.landmark_mask,
        )
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        step += 1
        frames_seen += config.batch_size
        for key, value in stats.items():
            running[key] = 0.9 * running.get(key, value) + 0.1 * value
        bar.update(1)
        bar.set_postfix({k: f"{v:.1f}" for k, v in running.items()})
        if step % 10 == 0:
            for key, value in stats.items():
                writer.add_scalar(f"train/{key}", value, step)
            writer.add_scalar("train/lr", config.lr_at(step - 1), step)
        if step % config.val_every == 0 or step == config.steps:
            net.eval()
            predicted, _ = predict_landmarks(net, val_points)
            scores = joint_errors_mm(predicted, val_marks)
            elapsed = base_seconds + time.monotonic() - started
            record = {
                "step": step,
                "frames": frames_seen,
                "seconds": elapsed,
                **scores,
                "train_landmark_mm": running.get("landmark_mm"),
            }
            history.append(record)
            for key, value in scores.items():
                writer.add_scalar(f"val/{key}", value, step)
            if scores["landmark_mm"] < best:
                best = scores["landmark_mm"]
                save(best_path, step=step, scores=scores)
            save(
                last_path,
                step=step,
                best=best,
                history=history,
                optimiser=optimiser.state_dict(),
                generator=generator.get_state(),
                order_rng=order_rng.bit_generator.state,
                running=running,
            )
            with atomic_path(out / "history.json") as tmp:
                Path(tmp).write_text(json.dumps(history, indent=1))
            bar.write(
                f"step {step}: val landmarks {scores['landmark_mm']:.1f} mm, joints {scores['mpjpe24_mm']:.1f} mm "
                f"(best {best:.1f})"
            )
    bar.close()
    writer.close()
    return {"step": step, "best_landmark_mm": best, "history": history}


def evaluate_landmark_net(
    checkpoint: str | Path,
    dataset_root: str | Path,
    split: str = "test",
    windows: int = 100,
    n_points: int = 1024,
    one_view: bool = False,
    **dataset_options,
) -> dict:
    """The estimator alone on the first `windows` stored windows of `split` (all 30 frames):
    mean landmark error and 24-joint pelvis-relative MPJPE / PA-MPJPE in mm. `one_view`: each
    frame as one depth camera sees it (`n_points` of the stored points a seeded random viewpoint
    sees, as `FrameAugment.view` draws them in training)."""
    from h4d.eval.metrics import pa_mpjpe_mm

    net, payload = load_landmark_net(checkpoint)
    if one_view:
        stored, target = val_frames(dataset_root, windows, None, split, **dataset_options)
        points = one_view_frames(stored, n_points, dataset_root)
    else:
        points, target = val_frames(dataset_root, windows, n_points, split, **dataset_options)
    predicted, spread = predict_landmarks(net, points)
    scores = joint_errors_mm(predicted, target)
    pa = pa_mpjpe_mm(predicted[None, :, :24], target[None, :, :24])
    return {
        "split": split,
        "windows": int(len(points) // 30),
        "frames": int(len(points)),
        "n_points": n_points,
        "one_view": one_view,
        **scores,
        "pa_mpjpe24_mm": float(pa[0]),
        "step": payload.get("step"),
    }


def attach_landmarks(
    model_checkpoint: str | Path,
    landmark_checkpoint: str | Path,
    out: str | Path,
    lmm_path: str | Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    view_checkpoint: str | Path | None = None,
) -> dict:
    """A trained H4D checkpoint with the landmark estimator as its per-frame read-out
    (model.encoder.landmarks): every weight of the H4D network whose name and shape still
    fit is kept, the estimator's weights are put in, and `lmm_path` (optional) replaces the
    LMM. `view_checkpoint` (optional): a second estimator for one-sided input
    (model.encoder.view_landmarks; one trained with `landmarks train --view`). Returns what was kept and what starts untrained (e.g. the motion GRU's read-out
    and Motion-Comp's input after an LMM of another size: turn them off with overrides
    model.use_motion_comp=false model.encoder.landmark_motion_residual=false, or train
    stage 2 from the result)."""
    from h4d.body.model import BodyModel
    from h4d.config import apply_overrides, from_dict, to_dict
    from h4d.errors import CheckpointError
    from h4d.model.checkpoint import check_body, load_checkpoint, lmm_from_state, restore_matching, save_checkpoint
    from h4d.model.h4d import H4D
    from h4d.model.lmm import LinearMotionModel
    from h4d.train.config import RunConfig

    payload = load_checkpoint(model_checkpoint)
    net, lm_payload = load_landmark_net(landmark_checkpoint)
    run = from_dict(RunConfig, payload["config"], source=model_checkpoint)
    net_config = lm_payload["config"]["net"]
    run.model.encoder.landmarks = True
    run.model.encoder.landmark_point_widths = tuple(net_config["point_widths"])
    run.model.encoder.landmark_global_width = int(net_config["global_width"])
    run.model.encoder.landmark_head_widths = tuple(net_config["head_widths"])
    estimators = [(landmark_checkpoint, lm_payload)]
    view_net = None
    run.model.encoder.view_landmarks = view_checkpoint is not None
    if view_checkpoint is not None:
        view_net, view_payload = load_landmark_net(view_checkpoint)
        estimators.append((view_checkpoint, view_payload))
        view_config = view_payload["config"]["net"]
        run.model.encoder.view_landmark_point_widths = tuple(view_config["point_widths"])
        run.model.encoder.view_landmark_global_width = int(view_config["global_width"])
        run.model.encoder.view_landmark_head_widths = tuple(view_config["head_widths"])
    run = apply_overrides(run, list(overrides))
    run.model.__post_init__()
    body = BodyModel.load(run.body)
    check_body(payload, body)
    for path, estimator in estimators:
        if estimator.get("body", {}).get("fingerprint") not in (None, body.fingerprint):
            raise CheckpointError(
                f"{path}: the estimator was trained on another body "
                f"({estimator['body'].get('name')}) than the model's ({run.body})"
            )
    lmm = (
        LinearMotionModel.load(lmm_path, body.fingerprint)
        if lmm_path is not None
        else lmm_from_state(payload["lmm"], payload["path"])
    )
    if lmm_path is not None:  # the config records the file's thresholds, not the old ones
        run.lmm.variance_rot, run.lmm.variance_body = lmm.threshold_rot, lmm.threshold_body
        run.lmm.whiten, run.lmm.root_relative = lmm.whiten, lmm.root_relative
    model = H4D(run.model, body, lmm, hierarchy_cache=Path.home() / ".cache" / "h4d")
    kept, untrained = restore_matching(payload, model)
    model.encoder.landmark_net.load_state_dict(net.state_dict())
    if view_net is not None:
        model.encoder.view_landmark_net.load_state_dict(view_net.state_dict())
    estimator_weights = ("encoder.landmark_net.", "encoder.view_landmark_net.")
    untrained = [name for name in untrained if not name.startswith(estimator_weights)]
    extra = {
        **{k: v for k, v in payload["extra"].items() if k != "view_landmarks_from"},
        "landmarks_from": str(landmark_checkpoint),
        **({"view_landmarks_from": str(view_checkpoint)} if view_checkpoint is not None else {}),
        "attached_to": str(model_checkpoint),
        "untrained": untrained,
    }
    save_checkpoint(
        out,
        model,
        None,
        stage=payload["stage"],
        step=payload["step"],
        config=to_dict(run),
        body_name=run.body,
        extra=extra,
    )
    return {"out": str(out), "kept": kept, "untrained": untrained, "code_dim": model.motion_dim}
