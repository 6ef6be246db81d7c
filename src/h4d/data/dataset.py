"""`Open4DDataset`: 30-frame windows of a built CMU-Open4D folder as a torch Dataset.

    ds = Open4DDataset("data/open4d", "train", n_points=8192, seed=0)
    ds.set_epoch(3)
    item = ds[0]  # points (T,N,3), betas (10,), poses (T,72), trans (T,3),
                  # vertices_naked / vertices_clothed / offsets (T,V,3), keypoints (T,45,3), ids

Meshes, keypoints and points are translation-removed (`v_posed - transl`, the paper's
input frame); add `trans` to place them in the world. Training windows draw their
identity and points from (seed, epoch, index); validation from (seed, index); the
evaluation sets (test, test_id, novel) return the stored points. Training and validation
points are sampled on the fly (h4d.data.fast_sampling: a fused Warp CPU kernel when
warp-lang is installed, else the torch reference); one window costs ~30-50 ms of one
core, so run it single-threaded and parallelise with DataLoader workers.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from h4d.data import store
from h4d.data.compose import BodyLike, pose_window, seed_for
from h4d.data.pose_term import PoseOffsetsFn, stored_pose_term
from h4d.data.recombine import limb_chains, recombine_limbs
from h4d.data.windows import EVAL_SETS, WINDOW
from h4d.errors import InputError
from h4d.data.correspondences import point_correspondences, pose_part_ids
from h4d.data.fast_sampling import sample_points_full

SPLITS = ("train", "val", *EVAL_SETS)


@dataclass
class Batch:
    """The tensors of B windows that training and evaluation use (translation removed)."""

    points: torch.Tensor  # (B, T, N, 3) input point clouds
    betas: torch.Tensor  # (B, 10) shape
    poses: torch.Tensor  # (B, T, 72) axis-angle, frame 0 canonical
    vertices_naked: torch.Tensor  # (B, T, V, 3)
    offsets: torch.Tensor  # (B, T, V, 3) canonical clothing offsets, pose term included
    keypoints: torch.Tensor  # (B, T, 45, 3)
    # Per-point targets of points sampled on the fly (training), None for stored points:
    point_parts: torch.Tensor | None = None  # (B, T, N) long, the body part of each point
    point_canonical: torch.Tensor | None = None  # (B, T, N, 3) its position on the template body

    def to(self, device, non_blocking: bool = False) -> "Batch":
        return Batch(
            **{
                f.name: None
                if getattr(self, f.name) is None
                else getattr(self, f.name).to(device, non_blocking=non_blocking)
                for f in fields(self)
            }
        )

    def replace(self, **changes: torch.Tensor) -> "Batch":
        return replace(self, **changes)

    def __len__(self) -> int:
        return int(self.points.shape[0])


def collate(items: list[dict]) -> Batch:
    """Dataset items -> a Batch, each field stacked along a new dim 0 (an optional field is
    None unless every item has it)."""

    def stacked(name: str) -> torch.Tensor | None:
        values = [item.get(name) for item in items]
        return None if any(v is None for v in values) else torch.stack(values)

    return Batch(**{f.name: stacked(f.name) for f in fields(Batch)})


def window_item(dataset: "Open4DDataset", index: int) -> dict:
    """dataset[index], with an out-of-range index a clear InputError (not an IndexError)."""
    if not 0 <= index < len(dataset):
        raise InputError(
            f"window {index} out of range: split '{dataset.split}' has {len(dataset)} windows", dataset.root
        )
    return dataset[index]


def window_title(item: dict, split: str, index: int) -> str:
    """A filmstrip title naming the window: split, index, clip@start, identity."""
    return f"{split} #{index}: {item['clip_name']}@{item['start']}, {item['identity_name']}"


class Open4DDataset(Dataset):
    def __init__(
        self,
        root: str | Path,
        split: str,
        n_points: int | None = 8192,
        seed: int = 0,
        body: BodyLike | None = None,
        pose_offsets_fn: PoseOffsetsFn | None = None,
        frames_per_window: int | None = None,
        recombine: float = 0.0,
    ):
        """`frames_per_window` (training windows only): K frames of each window, drawn at
        random and in order, instead of all 30 (per-frame training: stage 0). `recombine`
        (training windows only): the probability of each limb (legs, arms, head) taking its
        local rotations from a random frame of another training window (`h4d.data.recombine`;
        the frames of a window are then no longer a motion)."""
        if split not in SPLITS:
            raise InputError(f"unknown split '{split}', expected one of {SPLITS}", root)
        self.root = Path(root)
        self.split = split
        # None: every stored point of an evaluation set (8192 sampled for train / val)
        self.n_points = None if n_points is None else int(n_points)
        if self.n_points is not None and self.n_points < 1:
            raise InputError(f"n_points must be >= 1, got {n_points}", root)
        self.seed = int(seed)
        self.epoch = 0
        self.frames_per_window = None if frames_per_window in (None, 0) else int(frames_per_window)
        self.recombine = float(recombine)
        if not 0.0 <= self.recombine <= 1.0 or (self.recombine > 0 and split != "train"):
            raise InputError(f"recombine={recombine}: a probability in [0, 1], for training windows only", root)
        if self.frames_per_window is not None and (split != "train" or not 1 <= self.frames_per_window <= WINDOW):
            raise InputError(
                f"frames_per_window={frames_per_window}: 1..{WINDOW} frames of training windows only", root
            )
        self.manifest = store.load_manifest(self.root)
        if body is None:
            from h4d.body.model import BodyModel

            body = BodyModel.load(self.manifest["body"]["name"])
        if body.fingerprint != self.manifest["body"]["fingerprint"]:
            raise InputError(
                f"body fingerprint {body.fingerprint} differs from the one the dataset was built with "
                f"({self.manifest['body']['fingerprint']}); rebuild the dataset or load the same body",
                self.root / "manifest.json",
            )
        self.body = body
        self.part_ids = pose_part_ids(body.segmentation, body.parents, body.keypoint_joint_ids)  # (V,) of 24 parts
        self.clips = store.load_clips(self.root)
        self.identities = store.load_identities(self.root, body.num_vertices)
        self.limb_chains = limb_chains(body.parents) if self.recombine > 0 else []
        self.pose_offsets_fn = pose_offsets_fn or stored_pose_term(self.manifest["pose_offsets"], self.identities, body)
        windows = store.load_windows(self.root)
        if split not in windows:
            raise InputError(f"windows of split '{split}' are missing", self.root / "windows.npz")
        self.windows = windows[split].astype(np.int64)  # (N, 2) train, (N, 3) otherwise
        if self.n_points is None and split not in EVAL_SETS:
            self.n_points = 8192
        self._check_windows()
        self.train_identities = np.flatnonzero(self.identities.splits == "train")
        self.points = None
        if split in EVAL_SETS:
            self.points = store.load_points(self.root, split)
            if self.n_points is None:
                self.n_points = int(self.points.shape[2])
            if self.points.shape[:2] != (len(self.windows), WINDOW):
                raise InputError(
                    f"stored points {self.points.shape} do not match {len(self.windows)} windows",
                    self.root / "points" / f"{split}.npy",
                )
            if self.points.shape[2] < self.n_points:
                raise InputError(
                    f"{self.points.shape[2]} stored points per frame, {self.n_points} requested",
                    self.root / "points" / f"{split}.npy",
                )

    def _check_windows(self) -> None:
        w, lengths = self.windows, np.diff(self.clips.frame_offsets)
        path = self.root / "windows.npz"
        if w.ndim != 2 or w.shape[1] != (2 if self.split == "train" else 3):
            raise InputError(f"windows of '{self.split}' have shape {w.shape}", path)
        if len(w) and (
            w[:, 0].min() < 0
            or w[:, 0].max() >= len(lengths)
            or (w[:, 1] < 0).any()
            or (w[:, 1] + WINDOW > lengths[w[:, 0]]).any()
        ):
            raise InputError(f"windows of '{self.split}' fall outside their clips", path)
        if w.shape[1] == 3 and len(w) and (w[:, 2].min() < 0 or w[:, 2].max() >= len(self.identities)):
            raise InputError(f"windows of '{self.split}' name unknown identities", path)

    def set_epoch(self, epoch: int) -> None:
        """Training windows draw a new identity and new points every epoch."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.windows)

    def _identity_and_generator(self, index: int) -> tuple[int, torch.Generator]:
        if self.split == "train":
            key = seed_for(self.seed, self.epoch, index)
            identity = int(self.train_identities[key % len(self.train_identities)])
            return identity, torch.Generator().manual_seed(seed_for(self.seed, self.epoch, index, 1))
        return int(self.windows[index, 2]), torch.Generator().manual_seed(seed_for(self.seed, index, 1))

    def _recombined(self, poses: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """poses (K, 72) with each limb, at probability `recombine`, from a random frame of a
        random training window (its local rotations only: the root is the frame's own)."""
        k, c = len(poses), len(self.limb_chains)
        take = torch.rand(k, c, generator=generator) < self.recombine
        windows = torch.randint(len(self.windows), (k, c), generator=generator).numpy()
        frames = torch.randint(WINDOW, (k, c), generator=generator).numpy()
        rows = self.clips.frame_offsets[self.windows[windows, 0]] + self.windows[windows, 1] + frames
        donors = torch.from_numpy(np.ascontiguousarray(self.clips.poses[rows], dtype=np.float32))
        return recombine_limbs(poses, donors, take, self.limb_chains)

    def __getitem__(self, index: int) -> dict:
        if not 0 <= index < len(self):
            raise IndexError(index)
        clip, start = int(self.windows[index, 0]), int(self.windows[index, 1])
        identity, generator = self._identity_and_generator(index)
        poses, trans = self.clips.window(clip, start, WINDOW)
        if self.frames_per_window is not None:
            frames = torch.randperm(WINDOW, generator=generator)[: self.frames_per_window].sort().values.numpy()
            poses, trans = poses[frames], trans[frames]
        poses_t = torch.from_numpy(np.ascontiguousarray(poses, dtype=np.float32))
        if self.recombine > 0:
            poses_t = self._recombined(poses_t, generator)
        betas = torch.from_numpy(np.ascontiguousarray(self.identities.betas[identity], dtype=np.float32))
        offsets = torch.from_numpy(np.ascontiguousarray(self.identities.offsets[identity], dtype=np.float32))
        meshes = pose_window(self.body, self.pose_offsets_fn, identity, betas, offsets, poses_t)
        targets = {}  # per-point targets exist only for points sampled here
        if self.points is not None:
            stored = np.asarray(self.points[index, :, : self.n_points], dtype=np.float32)
            points = torch.from_numpy(stored)
        else:
            samples = sample_points_full(meshes["vertices_clothed"], self.body.faces, self.n_points, generator)
            points = samples.points
            parts, canonical = point_correspondences(samples, self.body.faces, self.part_ids, self.body.v_template)
            targets = {"point_parts": parts, "point_canonical": canonical}
        return {
            "points": points,
            **targets,
            "betas": betas,
            "poses": poses_t,
            "trans": torch.from_numpy(np.ascontiguousarray(trans, dtype=np.float32)),
            **meshes,
            "identity": identity,
            "identity_name": str(self.identities.names[identity]),
            "clip": clip,
            "clip_name": str(self.clips.names[clip]),
            "start": start,
        }
