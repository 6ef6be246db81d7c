"""Checkpoints of a trained H4D (written by `h4d train`, read by evaluation and the
applications, so they live beside the model): model, optimizer, step, config, the LMM, the body fingerprint and
RNG states, written atomically and loaded with `torch.load(weights_only=True)`.

The body's arrays are not stored (only its name and fingerprint: the body is a shipped
asset), nor the LMM's buffers inside the model state (the LMM is stored once, whole).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from h4d.config import diff_configs
from h4d.errors import CheckpointError, InputError
from h4d.io import atomic_path, own_version, written_by
from h4d.model.h4d import H4D
from h4d.model.lmm import PCA, LinearMotionModel

CHECKPOINT_FORMAT = 1
CHECKPOINT_KIND = "h4d-train"
_NOT_STORED = ("body.", "lmm.")  # prefixes of model state that the checkpoint keeps elsewhere
# Stopping budgets may change between a run and its resumption.
RESUMABLE_KEYS = tuple(f"train.stage{s}.{k}" for s in (0, 1, 2) for k in ("max_steps", "max_minutes"))
# The learning-rate schedule may change when a run is resumed (e.g. decaying earlier than
# planned); `check_config` returns those differences so the caller can say so.
SCHEDULE_KEYS = tuple(
    f"train.stage{s}.{k}"
    for s in (0, 1, 2)
    for k in ("lr", "lr_decayed", "lr_decay_step", "encoder_lr_scale", "warmup_steps")
)


# ------------------------------------------------------------------ LMM <-> tensors
def lmm_state(lmm: LinearMotionModel | None) -> dict | None:
    if lmm is None:
        return None
    state = {"metadata": json.dumps(lmm.metadata())}
    for part in ("rot", "body"):
        state[f"mean_{part}"] = getattr(lmm, f"mean_{part}").detach().cpu().double()
        state[f"components_{part}"] = getattr(lmm, f"components_{part}").detach().cpu().double()
        state[f"explained_variance_{part}"] = torch.from_numpy(getattr(lmm, f"explained_variance_{part}").copy())
        state[f"explained_variance_ratio_{part}"] = torch.from_numpy(
            getattr(lmm, f"explained_variance_ratio_{part}").copy()
        )
    return state


def lmm_from_state(state: dict | None, path: str | Path | None = None) -> LinearMotionModel | None:
    if state is None:
        return None
    try:
        meta = json.loads(state["metadata"])
        parts = {
            part: PCA(
                mean=state[f"mean_{part}"].numpy(),
                components=state[f"components_{part}"].numpy(),
                explained_variance=state[f"explained_variance_{part}"].numpy(),
                explained_variance_ratio=state[f"explained_variance_ratio_{part}"].numpy(),
            )
            for part in ("rot", "body")
        }
        return LinearMotionModel.from_parts(parts["rot"], parts["body"], meta, path)
    except (KeyError, TypeError, ValueError, json.JSONDecodeError, InputError) as exc:
        raise CheckpointError(f"{path}: the stored linear motion model is malformed ({exc})") from None


# ------------------------------------------------------------------ save / load
def model_state(model: H4D) -> dict[str, torch.Tensor]:
    return {k: v for k, v in model.state_dict().items() if not k.startswith(_NOT_STORED)}


def weights_checksum(state: dict[str, torch.Tensor]) -> str:
    """sha256 over every stored tensor's name, dtype, shape and bytes: a flipped bit in the
    weights (a damaged download, a bad disk) is caught at load instead of evaluating silently."""
    digest = hashlib.sha256()
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.view(torch.uint8).numpy().tobytes() if tensor.numel() else b"")
    return digest.hexdigest()


def save_checkpoint(
    path: str | Path,
    model: H4D,
    optimizer: torch.optim.Optimizer | None,
    *,
    stage: int,
    step: int,
    config: dict,
    body_name: str,
    extra: dict[str, Any] | None = None,
) -> None:
    body = model.body
    payload = {
        "format": CHECKPOINT_FORMAT,
        "kind": CHECKPOINT_KIND,
        "h4d_version": own_version(),  # which h4d wrote it: named when a later h4d cannot read it
        "stage": int(stage),
        "step": int(step),
        "model": model_state(model),
        "weights_sha256": weights_checksum(model_state(model)),
        "optimizer": None if optimizer is None else optimizer.state_dict(),
        "config": json.dumps(config),
        "lmm": lmm_state(model.lmm),
        "body": {"name": str(body_name), "fingerprint": str(body.fingerprint), "num_vertices": int(body.num_vertices)},
        "rng": {"torch": torch.get_rng_state(), "numpy": json.dumps(_numpy_rng_state())},
        "extra": json.dumps(extra or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_checkpoint(path: str | Path) -> dict:
    """Read and sanity-check a checkpoint; `config` and `extra` come back as dicts."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, pickle errors, foreign files
        raise CheckpointError(f"{path}: cannot read checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("kind") != CHECKPOINT_KIND:
        raise CheckpointError(f"{path}: not an h4d training checkpoint")
    if payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{path}: checkpoint format {payload.get('format')} ({written_by(payload)}); "
            f"this h4d ({own_version()}) reads format {CHECKPOINT_FORMAT}"
        )
    missing = [
        k for k in ("stage", "step", "model", "optimizer", "config", "lmm", "body", "rng", "extra") if k not in payload
    ]
    if missing:
        raise CheckpointError(f"{path}: checkpoint is missing {missing}")
    try:
        payload["config"] = json.loads(payload["config"])
        payload["extra"] = json.loads(payload["extra"])
    except (TypeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: malformed checkpoint metadata ({exc})") from None
    stored = payload.get("weights_sha256")  # absent in checkpoints written before it existed
    if stored is not None and weights_checksum(payload["model"]) != stored:
        raise CheckpointError(f"{path}: the weights do not match their checksum (the file is damaged)")
    payload["path"] = path
    return payload


def check_body(payload: dict, body: torch.nn.Module) -> None:
    stored = payload["body"]
    if stored.get("fingerprint") != body.fingerprint:
        raise CheckpointError(
            f"{payload['path']}: checkpoint was trained with body '{stored.get('name')}' "
            f"(fingerprint {str(stored.get('fingerprint'))[:12]}, {stored.get('num_vertices')} vertices); the body model "
            f"loaded now has fingerprint {body.fingerprint[:12]} ({body.num_vertices} vertices)"
        )


def check_config(
    payload: dict, config: dict, section: str | None = None, schedule_may_change: bool = False
) -> list[str]:
    """The stored config (or one `section` of it) must equal `config`'s, stopping budgets
    aside (and, with `schedule_may_change`, the learning-rate schedule: the keys that differ
    there are returned)."""
    stored = payload["config"]
    if section is not None:
        stored, config = {section: stored.get(section, {})}, {section: config.get(section, {})}
    allowed = RESUMABLE_KEYS + (SCHEDULE_KEYS if schedule_may_change else ())
    differences = diff_configs(stored, config)
    differing = [k for k in differences if k not in allowed]
    if differing:
        shown = ", ".join(differing[:8]) + (" ..." if len(differing) > 8 else "")
        raise CheckpointError(f"{payload['path']}: checkpoint config differs from the current config in: {shown}")
    return [k for k in differences if k in SCHEDULE_KEYS]


def restore_matching(payload: dict, model: H4D) -> tuple[int, list[str]]:
    """Copy every stored weight whose name and shape match the model's, and widen those the
    model's encoder grew (wider per-frame PointNet: h4d.model.widen, the stored function is
    kept exactly); returns the number restored and the names of the model's tensors that
    kept their initialisation (a warm start across configs)."""
    own = model_state(model)
    state, stored_encoder = _deepened(payload, model)
    matching = {k: v for k, v in state.items() if k in own and tuple(v.shape) == tuple(own[k].shape)}
    restored = {**matching, **_widened(payload, model, state, own, stored_encoder)}
    model.load_state_dict(restored, strict=False)
    return len(restored), sorted(k for k in own if k not in restored)


def _stored_encoder(payload: dict, model: H4D):
    """The stored encoder config, or None when the model's encoder cannot grow from it."""
    from h4d.config import from_dict
    from h4d.model.config import EncoderConfig

    config = payload.get("config")
    if not hasattr(getattr(model.encoder, "temporal", None), "widening_segments") or not isinstance(config, dict):
        return None
    return from_dict(
        EncoderConfig, config.get("model", {}).get("encoder", {}), source=payload["path"], prefix="model.encoder."
    )


def _deepened(payload: dict, model: H4D):
    """The stored state with the per-frame PointNet deepened to the model's layer count when
    it has more (h4d.model.widen.deepen_layers, at the stored width), and the stored encoder
    config as the deepened network's (so widening then applies on top)."""
    from dataclasses import replace

    from h4d.model.widen import deepen_layers

    state, stored = payload["model"], _stored_encoder(payload, model)
    new = getattr(model.encoder.temporal, "encoder_config", None) if stored is not None else None
    if new is None or new.frame_layers <= stored.frame_layers:
        return state, stored
    prefix = "encoder.temporal.frame_pointnet.layers."
    try:
        deepened = deepen_layers(state, prefix, stored.frame_layers, new.frame_layers, stored.frame_hidden)
    except (KeyError, ValueError) as exc:
        raise CheckpointError(
            f"{payload['path']}: cannot deepen the stored per-frame PointNet "
            f"({stored.frame_layers} -> {new.frame_layers} layers: {exc})"
        ) from None
    return {**state, **deepened}, replace(stored, frame_layers=new.frame_layers)


def _widened(payload: dict, model: H4D, state: dict, own: dict, stored_encoder) -> dict[str, torch.Tensor]:
    from h4d.model.widen import widen_state

    if stored_encoder is None:
        return {}
    temporal = model.encoder.temporal
    prefix = "encoder.temporal."
    segments = {prefix + k: v for k, v in temporal.widening_segments(stored_encoder).items()}
    candidates = {k: v for k, v in state.items() if k in segments}
    try:
        return widen_state(candidates, own, segments)
    except ValueError as exc:
        raise CheckpointError(f"{payload['path']}: cannot widen the stored encoder into this one ({exc})") from None


def restore_model(payload: dict, model: H4D) -> None:
    state = payload["model"]
    expected = set(model_state(model))
    missing, unexpected = expected - set(state), set(state) - expected
    if missing or unexpected:
        raise CheckpointError(
            f"{payload['path']}: model weights do not fit this network "
            f"(missing {sorted(missing)[:4]}, unexpected {sorted(unexpected)[:4]})"
        )
    try:
        model.load_state_dict(state, strict=False)
    except RuntimeError as exc:  # shape mismatches
        raise CheckpointError(f"{payload['path']}: model weights do not fit this network ({exc})") from None


def restore_rng(payload: dict) -> None:
    torch.set_rng_state(payload["rng"]["torch"])
    state = json.loads(payload["rng"]["numpy"])
    np.random.set_state((state[0], np.array(state[1], dtype=np.uint32), *state[2:]))


def _numpy_rng_state() -> list:
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    return [kind, keys.tolist(), int(pos), int(has_gauss), float(gauss)]


def decoded_stage(stage: int) -> int:
    """The decoder stage a network trained in `stage` is scored with: a stage-0 network (the
    per-point head pretrained alone) decodes its LMM body, as stage 1."""
    return max(int(stage), 1)


def load_trained_model(checkpoint: str | Path, device: str = "cpu") -> tuple[H4D, int, dict]:
    """(H4D in eval mode, its stage, the checkpoint payload) from a training checkpoint: the
    network is rebuilt from the stored model config, body name and LMM; the stage is the one
    it decodes as (`decoded_stage`)."""
    from h4d.body.model import BodyModel
    from h4d.config import from_dict
    from h4d.model.config import H4DConfig

    payload = load_checkpoint(checkpoint)
    config = payload["config"]
    if not isinstance(config, dict) or "model" not in config or "body" not in config:
        raise CheckpointError(f"{payload['path']}: the stored config has no model or body section")
    model_config = from_dict(H4DConfig, config["model"], source=checkpoint, prefix="model.")
    body = BodyModel.load(config["body"])
    check_body(payload, body)
    model = H4D(
        model_config,
        body,
        lmm_from_state(payload["lmm"], payload["path"]),
        hierarchy_cache=Path.home() / ".cache" / "h4d",
    )
    restore_model(payload, model)
    return model.to(device).eval(), decoded_stage(payload["stage"]), payload


RESUME_KIND = "h4d-train-resume"


def split_for_release(source: str | Path, release: str | Path, resume: str | Path, half: bool = False) -> dict:
    """A training checkpoint as two files: `release` (no optimizer state: what evaluation and
    the applications load) and `resume` (the optimizer, RNG and step that `join_release`
    puts back, so a later run continues bitwise exactly from the shipped model)."""
    payload = load_checkpoint(source)
    info = export_model(source, release, half=half)
    part = {
        "format": CHECKPOINT_FORMAT,
        "kind": RESUME_KIND,
        "h4d_version": own_version(),
        "stage": payload["stage"],
        "step": payload["step"],
        "optimizer": payload["optimizer"],
        "rng": payload["rng"],
    }
    with atomic_path(resume) as tmp:
        torch.save(part, tmp)
    return {**info, "resume": str(resume), "resume_bytes": Path(resume).stat().st_size}


def join_release(release: str | Path, resume: str | Path, target: str | Path) -> dict:
    """The full training checkpoint (`last.pt` of a run folder) from `split_for_release`'s two files."""
    payload = load_checkpoint(release)
    resume = Path(resume)
    try:
        part = torch.load(resume, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise CheckpointError(f"{resume}: cannot read the resume state ({type(exc).__name__}: {exc})") from None
    if not isinstance(part, dict) or part.get("kind") != RESUME_KIND:
        raise CheckpointError(f"{resume}: not an h4d resume-state file")
    if (part.get("stage"), part.get("step")) != (payload["stage"], payload["step"]):
        raise CheckpointError(
            f"{resume}: resume state of stage {part.get('stage')} step {part.get('step')} does not "
            f"belong to {release} (stage {payload['stage']} step {payload['step']})"
        )
    payload.pop("path")
    payload["optimizer"], payload["rng"] = part["optimizer"], part["rng"]
    payload["config"] = json.dumps(payload["config"])
    extra = dict(payload["extra"])
    extra.pop("exported_from", None)
    payload["extra"] = json.dumps(extra)
    with atomic_path(target) as tmp:
        torch.save(payload, tmp)
    return {"target": str(target), "stage": payload["stage"], "step": payload["step"]}


def export_model(source: str | Path, target: str | Path, half: bool = False) -> dict:
    """Write a release copy of a checkpoint without the optimizer state (a third of the size;
    it evaluates and initialises like the original but cannot `--resume` bitwise). half:
    floating-point weights stored as float16 (half again; loading casts them back to the
    model's float32 — use it only where the evaluation is unchanged, RESULTS.md)."""
    payload = load_checkpoint(source)
    payload.pop("path")
    payload["optimizer"] = None
    if half:
        payload["model"] = {k: v.half() if v.is_floating_point() else v for k, v in payload["model"].items()}
    payload["weights_sha256"] = weights_checksum(payload["model"])  # also for checkpoints written before it
    payload["config"] = json.dumps(payload["config"])
    payload["extra"] = json.dumps({**payload["extra"], "exported_from": str(source)})
    with atomic_path(target) as tmp:
        torch.save(payload, tmp)
    return {
        "source": str(source),
        "target": str(target),
        "bytes": Path(target).stat().st_size,
        "stage": payload["stage"],
        "step": payload["step"],
    }
