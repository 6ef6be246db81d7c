"""The per-frame training cache: posed, sampled frames written once, read at compute speed.

    build_frame_cache(dataset_root, out, frames=60_000, points=2048, seed=0)
    cache = FrameCache(out)                        # memory-mapped, read-only
    batch = cache.batch(indices, n_points=1024, generator=g, augment=FrameAugment())
    batch.points (B, N, 3), batch.landmarks (B, L, 3), batch.poses (B, 72), batch.betas (B, 10)

Posing a body, adding its clothing and sampling its surface costs ~40 ms of one core per
frame; a per-frame network's step costs a fraction of that. A training loop that poses
its own frames spends most of its time waiting. The cache holds, per frame drawn from
random training windows (every clip and training identity): the points on the clothed
surface (float16; each point's body part beside it), the landmarks of `h4d.data.landmarks`
on the naked body, the pose, β, identity and clip. The `test`, `test_id` and `novel`
motions are never read: only the `train` split's windows.

Augmentations are applied at load where they are exact: a turn about the vertical axis
(points and landmarks turn together; the root rotation turns with them), a uniform scale
(a taller or shorter person with the same pose), a left-right mirror image (points and
landmarks reflected through the body's sagittal plane, each left landmark swapped with its right
one, the pose mirrored joint by joint: the mirror image of a person doing a motion is a person
doing the mirrored motion, so the training poses double; a landmark whose reflection is not
another landmark gets no target in a mirrored frame), a tilt about a random horizontal axis,
a random subset of the stored points and Gaussian sensor noise on the points (the targets stay
on the body).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from h4d.body.rotations import yaw_matrices
from h4d.errors import InputError
from h4d.io import load_npy, own_version, written_by

CACHE_VERSION = 1
ARRAYS = {  # name -> (dtype, per-frame shape given points P and landmarks L)
    "points": (np.float16, lambda p, l: (p, 3)),
    "point_parts": (np.uint8, lambda p, l: (p,)),
    "landmarks": (np.float32, lambda p, l: (l, 3)),
    "poses": (np.float32, lambda p, l: (72,)),
    "betas": (np.float32, lambda p, l: (10,)),
    "identity": (np.int32, lambda p, l: ()),
    "clip": (np.int32, lambda p, l: ()),
}


@dataclass
class FrameAugment:
    """Load-time augmentations (all exact: the targets move with the points)."""

    yaw: bool = True  # a uniform turn about the vertical (Y) axis
    scale: float = 0.0  # uniform scale drawn from [1 - scale, 1 + scale]
    noise_m: float = 0.0  # Gaussian noise of this sigma (metres) on the points only
    mirror: float = 0.0  # probability of the left-right mirror image (x -> -x, left <-> right)
    tilt_deg: float = 0.0  # a turn about a random horizontal axis by up to this angle
    # probability of a frame as one depth camera gives it: only the points a random viewpoint
    # sees (h4d.geometry.visibility), drawn with repeats when fewer than asked
    view: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.view <= 1.0:
            raise InputError(f"augment view is a probability in [0, 1], got {self.view}")
        if not 0.0 <= self.mirror <= 1.0:
            raise InputError(f"augment mirror is a probability in [0, 1], got {self.mirror}")
        if not 0.0 <= self.tilt_deg <= 90.0:
            raise InputError(f"augment tilt must be in [0, 90] degrees, got {self.tilt_deg}")
        if not 0.0 <= self.scale < 0.5:
            raise InputError(f"augment scale must be in [0, 0.5), got {self.scale}")
        if not 0.0 <= self.noise_m < 0.1:
            raise InputError(f"augment noise must be in [0, 0.1) m, got {self.noise_m}")


@dataclass
class FrameBatch:
    points: torch.Tensor  # (B, N, 3) metres, translation removed
    landmarks: torch.Tensor  # (B, L, 3) the first 24 are SMPL's joints
    poses: torch.Tensor  # (B, 72) axis-angle (the root turned with the yaw augmentation)
    betas: torch.Tensor  # (B, 10)
    point_parts: torch.Tensor  # (B, N) long
    landmark_mask: torch.Tensor | None = None  # (B, L) bool: landmarks with a target (None = all)


def _meta_path(root: Path) -> Path:
    return root / "cache.json"


def build_frame_cache(
    dataset_root: str | Path,
    out: str | Path,
    frames: int = 60_000,
    points: int = 2048,
    seed: int = 0,
    frames_per_window: int = 4,
    force: bool = False,
    progress: bool = True,
    recombine: float = 0.0,
    **dataset_options,
) -> Path:
    """Draw `frames` training frames (`frames_per_window` from each of frames / k random
    training windows, each with its own identity and surface sample) from the dataset at
    `dataset_root` into the folder `out`. A different `seed` draws different windows,
    identities and points. `recombine` > 0 gives each frame's limbs, at that probability
    each, the local rotations of another training frame (`h4d.data.recombine`). Written into a temporary folder and renamed, so a stopped build
    leaves no half cache; an existing cache is replaced only with `force`. `dataset_options`
    go to Open4DDataset (body, pose_offsets_fn: for a dataset built with other parts)."""
    from tqdm import tqdm

    from h4d.data.dataset import Open4DDataset
    from h4d.data.landmarks import NUM_LANDMARKS, landmarks, surface_landmark_ids

    out = Path(out)
    if frames < frames_per_window or frames_per_window < 1 or points < 1:
        raise InputError(
            f"a cache needs frames >= frames_per_window >= 1 and points >= 1, got "
            f"{frames}, {frames_per_window}, {points}"
        )
    if out.exists():
        if not _meta_path(out).is_file():
            raise InputError("exists and is not a frame cache (no cache.json): refusing to replace it", out)
        if not force:
            raise InputError("a frame cache is already there (pass force to rebuild it)", out)
    dataset = Open4DDataset(
        dataset_root,
        "train",
        n_points=points,
        seed=seed,
        frames_per_window=frames_per_window,
        recombine=recombine,
        **dataset_options,
    )
    ids = surface_landmark_ids(dataset.body)
    windows = frames // frames_per_window
    frames = windows * frames_per_window
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(dataset), size=windows, replace=windows > len(dataset))
    tmp = out.with_name(out.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    arrays = {
        name: np.lib.format.open_memmap(
            tmp / f"{name}.npy", mode="w+", dtype=dtype, shape=(frames, *shape(points, NUM_LANDMARKS))
        )
        for name, (dtype, shape) in ARRAYS.items()
    }
    k = frames_per_window
    for w, index in enumerate(tqdm(chosen, desc="frame cache", unit="window", disable=not progress)):
        dataset.set_epoch(w)  # a new identity and point draw for every pick, repeats included
        item = dataset[int(index)]
        rows = slice(w * k, (w + 1) * k)
        arrays["points"][rows] = item["points"].numpy().astype(np.float16)
        arrays["point_parts"][rows] = item["point_parts"].numpy().astype(np.uint8)
        joints = item["keypoints"][:, :24]
        arrays["landmarks"][rows] = landmarks(joints, item["vertices_naked"], ids).numpy()
        arrays["poses"][rows] = item["poses"].numpy()
        arrays["betas"][rows] = item["betas"].numpy()
        arrays["identity"][rows] = item["identity"]
        arrays["clip"][rows] = item["clip"]
    for array in arrays.values():
        array.flush()
    del arrays
    meta = {
        "version": CACHE_VERSION,
        "h4d_version": own_version(),
        "frames": frames,
        "points": points,
        "landmarks": NUM_LANDMARKS,
        "seed": seed,
        "frames_per_window": k,
        "recombine": recombine,
        "dataset": str(Path(dataset_root).resolve()),
        "body": dataset.manifest["body"],
        "surface_landmark_ids": ids.tolist(),
    }
    _meta_path(tmp).write_text(json.dumps(meta, indent=1))
    if out.exists():
        old = out.with_name(out.name + ".old")
        if old.exists():
            shutil.rmtree(old)
        os.replace(out, old)
        os.replace(tmp, out)
        shutil.rmtree(old)
    else:
        os.replace(tmp, out)
    return out


class FrameCache:
    """A built cache, memory-mapped read-only; `batch` gathers and augments frames."""

    def __init__(self, root: str | Path, body=None):
        self.root = Path(root)
        self.body = body  # the body the cache was drawn on (loaded by name when None and needed)
        meta_path = _meta_path(self.root)
        if not meta_path.is_file():
            raise InputError("not a frame cache (no cache.json): build it with `h4d landmarks cache`", self.root)
        try:
            self.meta = json.loads(meta_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise InputError(f"cache.json is unreadable: {error}", meta_path) from None
        if self.meta.get("version") != CACHE_VERSION:
            raise InputError(
                f"frame cache version {self.meta.get('version')} ({written_by(self.meta)}); this h4d "
                f"({own_version()}) reads version {CACHE_VERSION}: rebuild it with `h4d landmarks cache`",
                meta_path,
            )
        self.arrays: dict[str, np.ndarray] = {}
        self._partners: torch.Tensor | None = None
        frames, points, marks = self.meta["frames"], self.meta["points"], self.meta["landmarks"]
        for name, (dtype, shape) in ARRAYS.items():
            path = self.root / f"{name}.npy"
            array = load_npy(path, f"the frame cache's {name}", mmap=True)
            expected = (frames, *shape(points, marks))
            if array.shape != expected or array.dtype != dtype:
                raise InputError(
                    f"holds {array.dtype}{list(array.shape)}, expected {np.dtype(dtype)}{list(expected)}", path
                )
            self.arrays[name] = array

    def __len__(self) -> int:
        return int(self.meta["frames"])

    @property
    def stored_points(self) -> int:
        return int(self.meta["points"])

    def batch(
        self,
        indices: np.ndarray,
        n_points: int = 1024,
        generator: torch.Generator | None = None,
        augment: FrameAugment | None = None,
    ) -> FrameBatch:
        """Frames `indices` (B,), each with `n_points` of its stored points drawn at random
        (without replacement), augmented by `augment` (None = none)."""
        indices = np.sort(np.asarray(indices, dtype=np.int64))  # sorted reads of the memory map
        if len(indices) == 0:
            raise InputError(f"frame indices must be in [0, {len(self)}), got none", self.root)
        if indices.min() < 0 or indices.max() >= len(self):
            raise InputError(
                f"frame indices must be in [0, {len(self)}), got {indices.min()}..{indices.max()}", self.root
            )
        if not 1 <= n_points <= self.stored_points:
            raise InputError(f"n_points must be in [1, {self.stored_points}], got {n_points}", self.root)
        g = generator if generator is not None else torch.Generator().manual_seed(0)
        batch = len(indices)
        pick = torch.rand(batch, self.stored_points, generator=g).argsort(dim=1)[:, :n_points].numpy()
        stored = self.arrays["points"][indices].astype(np.float32)  # (B, P, 3)
        if augment is not None and augment.view > 0:
            pick = one_view_picks(stored, pick, augment.view, g)
        points = torch.from_numpy(stored[np.arange(batch)[:, None], pick])
        parts = torch.from_numpy(self.arrays["point_parts"][indices][np.arange(batch)[:, None], pick].astype(np.int64))
        marks = torch.from_numpy(np.array(self.arrays["landmarks"][indices]))
        poses = torch.from_numpy(np.array(self.arrays["poses"][indices]))
        betas = torch.from_numpy(np.array(self.arrays["betas"][indices]))
        mask = None
        if augment is not None:
            if augment.mirror > 0:
                points, marks, poses, parts, mask = _mirror(
                    points, marks, poses, parts, self.mirror_partners(), augment.mirror, g
                )
            points, marks, poses = _augment(points, marks, poses, augment, g)
        return FrameBatch(
            points=points, landmarks=marks, poses=poses, betas=betas, point_parts=parts, landmark_mask=mask
        )

    def mirror_partners(self) -> torch.Tensor:
        """(L,) each landmark's mirror partner on the cache's body, -1 where it has none
        (`h4d.data.landmarks.mirror_partners`); computed once from the body file."""
        if self._partners is None:
            from h4d.body.model import BodyModel
            from h4d.data.landmarks import mirror_partners

            stored = self.meta["body"]
            body = self.body if self.body is not None else BodyModel.load(stored["name"])
            if body.fingerprint != stored["fingerprint"]:
                raise InputError(
                    f"the cache was drawn on body {stored['name']} ({stored['fingerprint']}), not {body.name} "
                    f"({body.fingerprint}): pass the cache's body",
                    self.root,
                )
            self._partners = mirror_partners(body, torch.as_tensor(self.meta["surface_landmark_ids"]))
        return self._partners


def _augment(
    points: torch.Tensor, marks: torch.Tensor, poses: torch.Tensor, augment: FrameAugment, g: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle

    batch = points.shape[0]
    turn = None
    if augment.tilt_deg > 0:
        heading = torch.rand(batch, generator=g) * (2 * torch.pi)  # the horizontal axis
        axis = torch.stack([torch.cos(heading), torch.zeros(batch), torch.sin(heading)], dim=1)
        angle = (torch.rand(batch, generator=g) * 2 - 1) * math.radians(augment.tilt_deg)
        turn = axis_angle_to_matrix(axis * angle[:, None])
    if augment.yaw:
        yaw = yaw_matrices(torch.rand(batch, generator=g) * (2 * torch.pi))  # (B, 3, 3)
        turn = yaw if turn is None else turn @ yaw
    if turn is not None:
        # about the origin (the root's translation is removed): points, landmarks and the
        # root's world rotation turn together; every other joint's rotation is local
        points = points @ turn.transpose(1, 2)
        marks = marks @ turn.transpose(1, 2)
        root = turn @ axis_angle_to_matrix(poses[:, :3])
        poses = torch.cat([matrix_to_axis_angle(root), poses[:, 3:]], dim=1)
    if augment.scale > 0:
        scale = 1.0 + (torch.rand(batch, 1, 1, generator=g) * 2 - 1) * augment.scale
        points, marks = points * scale, marks * scale
    if augment.noise_m > 0:
        points = points + torch.randn(points.shape, generator=g) * augment.noise_m
    return points, marks, poses


def one_view_picks(stored: np.ndarray, pick: np.ndarray, probability: float, g: torch.Generator) -> np.ndarray:
    """pick (B, n) stored-point indices; at `probability` per frame replaced by n of the points a
    random viewpoint sees (1.5-4 m from the points' centre, any heading, -10..30 degrees of
    elevation: where people put depth cameras), with repeats when it sees fewer than n."""
    from h4d.geometry.visibility import visible_points

    batch, n = pick.shape
    chosen = (torch.rand(batch, generator=g) < probability).numpy()
    draws = torch.rand(batch, 3, generator=g).double().numpy()
    pick = pick.copy()
    for b in np.flatnonzero(chosen):
        heading, elevation = draws[b, 0] * 2 * np.pi, np.radians(-10.0 + 40.0 * draws[b, 1])
        direction = np.array(
            [np.cos(elevation) * np.sin(heading), np.sin(elevation), np.cos(elevation) * np.cos(heading)]
        )
        camera = stored[b].mean(0) + (1.5 + 2.5 * draws[b, 2]) * direction
        seen = np.flatnonzero(visible_points(stored[b], camera))
        if len(seen) == 0:
            continue
        if len(seen) >= n:
            order = torch.randperm(len(seen), generator=g)[:n].numpy()
        else:
            order = torch.randint(len(seen), (n,), generator=g).numpy()
        pick[b] = seen[order]
    return pick


def _mirror(
    points: torch.Tensor,
    marks: torch.Tensor,
    poses: torch.Tensor,
    parts: torch.Tensor,
    partners: torch.Tensor,
    probability: float,
    g: torch.Generator,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Reflect the chosen frames through x = 0 (the body's sagittal plane in its rest frame,
    here any vertical plane: the root's turn is arbitrary). The reflection of a body's
    landmarks is the reflected body's landmarks with left and right swapped, where each has
    a mirror partner (`h4d.data.landmarks.mirror_partners`); the others get no target in a
    mirrored frame (mask False). A rotation R reflected by M = diag(-1, 1, 1) is M R M, in
    axis-angle (x, y, z) -> (x, -y, -z), and each joint swaps with its partner.
    Returns points, landmarks, poses, parts and the (B, L) mask of supervised landmarks."""
    flip = torch.rand(points.shape[0], generator=g) < probability
    valid = partners >= 0  # (L,)
    mask = torch.where(flip[:, None], valid[None], torch.ones_like(valid)[None])
    if not bool(flip.any()):
        return points, marks, poses, parts, mask
    reflect = torch.tensor([-1.0, 1.0, 1.0])
    joint_perm = partners[:24]
    source = partners.clamp_min(0)  # masked landmarks copy any row: they are not scored
    points = torch.where(flip[:, None, None], points * reflect, points)
    marks = torch.where(flip[:, None, None], marks[:, source] * reflect, marks)
    mirrored = (poses.reshape(-1, 24, 3)[:, joint_perm] * torch.tensor([1.0, -1.0, -1.0])).reshape(-1, 72)
    poses = torch.where(flip[:, None], mirrored, poses)
    parts = torch.where(flip[:, None], joint_perm[parts.clamp(0, 23)], parts)
    return points, marks, poses, parts, mask
