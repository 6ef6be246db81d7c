"""Write a CMU-Open4D dataset folder from clips, identities and a body (PROTOCOL.md).

`build_dataset` does the protocol work (splits, windows, stored evaluation points,
manifest); `h4d.data.sources` gathers its inputs from the real data or the embedded default.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

import h4d
from h4d.data import store
from h4d.data.compose import BodyLike, pose_window, seed_for
from h4d.data.pose_term import PoseOffsetsFn
from h4d.data.windows import (
    EVAL_SETS,
    FIRST_START,
    NOISE_SIGMAS_MM,
    WINDOW,
    EvalSet,
    draw_eval_set,
    enumerate_windows,
    split_validation,
)
from h4d.errors import InputError
from h4d.geometry.sampling import sample_surface


@dataclass
class BuildInputs:
    clips: store.Clips
    identities: store.Identities
    body: BodyLike
    body_name: str
    pose_offsets_fn: PoseOffsetsFn
    pose_offsets_name: str  # "module.function" that produced the pose term
    source: dict = field(default_factory=dict)  # what was used: kind, paths, input hashes


@dataclass
class BuildConfig:
    window_seed: int = 0  # evaluation windows, identity pairing, completion masks
    points_seed: int = 1  # stored evaluation point clouds
    n_points: int = 8192
    n_val: int = 100  # validation windows: at most 1 % of the training windows, at least 5
    eval_counts: dict = field(default_factory=lambda: {k: v[2] for k, v in EVAL_SETS.items()})


def build_dataset(inputs: BuildInputs, out: Path, config: BuildConfig = BuildConfig(), force: bool = False) -> dict:
    """Write the dataset folder `out`; returns the manifest.

    Atomic: every argument is checked before the disk is touched, the folder is built in a
    hidden sibling and swapped in whole at the end, so an interrupt or a late failure leaves
    the previous build (or nothing) in place, never a folder mixing two builds. Only an
    earlier h4d dataset (a folder with its manifest) or an empty folder is replaced; any other
    folder only with `force`."""
    out = Path(out)
    check_replaceable(out, force)
    _validate(inputs)
    check_build_config(config)
    staging = out.parent / f".{out.name}.building-{os.getpid()}"
    remove_stale_staging(out)
    shutil.rmtree(staging, ignore_errors=True)
    try:
        manifest = _build_into(inputs, staging, config)
        _swap_in(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return manifest


def remove_stale_staging(out: Path) -> list[Path]:
    """Remove the `.NAME.building-PID` / `.NAME.previous-PID` folders of builds whose process
    is gone (killed before it could clean up); a running build's are left alone."""
    removed = []
    if not out.parent.is_dir():
        return removed
    for kind in ("building", "previous"):
        for folder in out.parent.glob(f".{out.name}.{kind}-*"):
            pid = folder.name.rsplit("-", 1)[-1]
            if folder.is_dir() and pid.isdigit() and not _process_alive(int(pid)):
                shutil.rmtree(folder, ignore_errors=True)
                removed.append(folder)
    return removed


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def check_replaceable(out: Path, force: bool = False) -> None:
    """`out` may be written: absent, an empty folder, or an h4d dataset (its manifest.json
    says so). Anything else is a user's folder, and replacing it would delete what it holds."""
    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir() or out.is_symlink():
        raise InputError("exists and is not a folder", out)
    if force or not any(out.iterdir()):
        return
    try:
        manifest = json.loads((out / "manifest.json").read_text())
        is_dataset = isinstance(manifest, dict) and "format_version" in manifest and "counts" in manifest
    except (OSError, ValueError):
        is_dataset = False
    if not is_dataset:
        raise InputError(
            "holds files but is not an h4d dataset (no h4d manifest.json): refusing to replace it and "
            "delete what it holds; give a new or empty folder (or --force to replace it anyway)",
            out,
        )


def check_build_config(config: BuildConfig) -> None:
    """Refuse a build configuration that cannot work, before any data is read or written."""
    if not isinstance(config.n_points, int) or config.n_points < 1:
        raise InputError(f"points per frame must be a positive integer, got {config.n_points}", "--points")
    if config.n_val < 1:
        raise InputError(f"validation windows must be >= 1, got {config.n_val}", "BuildConfig.n_val")
    for name, count in config.eval_counts.items():
        if count is not None and count < 1:
            raise InputError(
                f"evaluation set '{name}' must have >= 1 windows or None (all), got {count}", "BuildConfig.eval_counts"
            )


def _swap_in(staging: Path, out: Path) -> None:
    """Replace `out` by the finished `staging` folder (two renames; the old build is removed last)."""
    old = out.parent / f".{out.name}.previous-{os.getpid()}"
    if out.exists():
        if not out.is_dir():
            raise InputError("exists and is not a folder", out)
        os.replace(out, old)
    os.replace(staging, out)
    shutil.rmtree(old, ignore_errors=True)


def _build_into(inputs: BuildInputs, out: Path, config: BuildConfig) -> dict:
    clips, ids = inputs.clips, inputs.identities
    t0 = time.time()
    rng = np.random.default_rng(config.window_seed)
    lengths = clips.lengths()
    by_split = {s: [c for c in range(len(clips)) if clips.splits[c] == s] for s in ("train", "test", "novel")}
    id_by_split = {s: np.flatnonzero(ids.splits == s) for s in ("train", "test")}
    for s in ("train", "test"):
        if len(id_by_split[s]) == 0:
            raise InputError(f"no '{s}' identities", "identities")

    train = enumerate_windows(lengths, by_split["train"])
    # each validation window drops up to 59 overlapping training windows: on small motion
    # sets (the embedded default) 100 of them would leave almost nothing to train on
    n_val = min(config.n_val, max(5, len(train) // 100))
    train, val = split_validation(train, n_val, rng)
    val = np.concatenate([val, rng.choice(id_by_split["train"], size=len(val))[:, None]], 1).astype(np.int64)
    eval_sets: dict[str, EvalSet] = {}
    for name, (motion_split, id_split, _) in EVAL_SETS.items():
        # novel: PROTOCOL's "all" windows, taken non-overlapping (stride 30 from frame 15)
        # so every frame is scored once and the stored points stay small
        stride = WINDOW if name == "novel" else 1
        pool = enumerate_windows(lengths, by_split[motion_split], stride=stride)
        es = draw_eval_set(name, pool, id_by_split[id_split], config.eval_counts.get(name), rng)
        if name == "novel":
            es.tasks = {"novel_motions": [0, len(es.windows)]}
        eval_sets[name] = es

    out.mkdir(parents=True, exist_ok=True)
    store.save_clips(out / "clips.npz", clips)
    store.save_identities(out / "identities.npz", ids)
    arrays = {"train": train.astype(np.int64), "val": val}
    for name, es in eval_sets.items():
        arrays[name] = es.windows
        arrays[f"{name}.completion_observed"] = es.completion_observed
        arrays[f"{name}.retarget_pairs"] = es.retarget_pairs
    store.save_npz_atomic(out / "windows.npz", **arrays)
    for set_index, (name, es) in enumerate(eval_sets.items()):
        points = render_points(
            inputs, es.windows, config.n_points, config.points_seed, set_index, desc=f"points {name}"
        )
        store.save_points(out / "points" / f"{name}.npy", points)

    manifest = {
        "files": store.file_records(out),
        "format_version": store.FORMAT_VERSION,
        "h4d_version": h4d.__version__,
        "versions": {"python": platform.python_version(), "numpy": np.__version__, "torch": torch.__version__},
        "created_unix": int(time.time()),
        "build_seconds": round(time.time() - t0, 1),
        "source": inputs.source,
        "body": {
            "name": inputs.body_name,
            "fingerprint": inputs.body.fingerprint,
            "num_vertices": inputs.body.num_vertices,
        },
        "pose_offsets": inputs.pose_offsets_name,
        "fps": clips.fps,
        "window": WINDOW,
        "seeds": {
            "windows": config.window_seed,
            "points": config.points_seed,
            "points_rule": "torch.Generator seeded with h4d.data.compose.seed_for(points, set_index, window)",
        },
        "points": {
            "per_frame": config.n_points,
            "dtype": "float16",
            "frame": "v_posed - transl",
            "sampling": "area-weighted on the clothed posed mesh (h4d.geometry.sampling)",
        },
        "noise_sigmas_mm": list(NOISE_SIGMAS_MM),
        "window_rules": {
            "train": f"every start from frame {FIRST_START} (stride 1) of the train clips, minus validation overlaps",
            "val": f"min({config.n_val}, max(5, 1% of training windows)) seeded training windows; training windows "
            "sharing a frame with one are dropped",
            "test, test_id": "seeded draw of up to 200 windows (stride-1 pool); tasks on 100 or 50 use the first ones",
            "novel": f"all non-overlapping windows of the novel clips: starts {FIRST_START}, {FIRST_START + WINDOW}, ...",
        },
        "counts": {
            "clips": {s: len(c) for s, c in by_split.items()},
            "frames": {s: int(sum(lengths[c] for c in cs)) for s, cs in by_split.items()},
            "identities": {s: int(len(v)) for s, v in id_by_split.items()},
            "windows": {
                "train": int(len(train)),
                "val": int(len(val)),
                **{k: int(len(e.windows)) for k, e in eval_sets.items()},
            },
        },
        "eval_sets": {
            name: {
                "motions": EVAL_SETS[name][0],
                "identities": EVAL_SETS[name][1],
                "windows": int(len(es.windows)),
                "tasks": es.tasks,
                "retarget_pairs": int(len(es.retarget_pairs)),
            }
            for name, es in eval_sets.items()
        },
    }
    store.save_json(out / "manifest.json", manifest)  # last: a folder without it is incomplete
    return manifest


def render_points(
    inputs: BuildInputs, windows: np.ndarray, n_points: int, seed: int, set_index: int, desc: str = "points"
) -> np.ndarray:
    """(W, 3) [clip, start, identity] -> (W, 30, n_points, 3) float16 translation-removed points."""
    out = np.zeros((len(windows), WINDOW, n_points, 3), dtype=np.float16)
    faces = inputs.body.faces
    for w, (clip, start, identity) in enumerate(tqdm(windows, desc=desc, unit="window", leave=False)):
        poses, _ = inputs.clips.window(int(clip), int(start), WINDOW)
        meshes = pose_window(
            inputs.body,
            inputs.pose_offsets_fn,
            int(identity),
            torch.from_numpy(inputs.identities.betas[identity]).float(),
            torch.from_numpy(inputs.identities.offsets[identity]).float(),
            torch.from_numpy(np.ascontiguousarray(poses)).float(),
        )
        g = torch.Generator().manual_seed(seed_for(seed, set_index, w))
        out[w] = sample_surface(meshes["vertices_clothed"], faces, n_points, g).numpy().astype(np.float16)
    return out


def _validate(inputs: BuildInputs) -> None:
    c, ids, v = inputs.clips, inputs.identities, inputs.body.num_vertices
    if len(c) == 0:
        raise InputError("no motion clips to build from", "clips")
    bad = sorted(set(c.splits.tolist()) - {"train", "test", "novel"})
    if bad:
        raise InputError(f"unknown motion splits {bad} (expected train/test/novel)", "clips")
    if ids.offsets.shape[1:] != (v, 3):
        raise InputError(f"identity offsets are {ids.offsets.shape[1:]}, the body has ({v}, 3)", "identities")
