"""Pose one identity through one window: naked and clothed meshes, canonical offsets
(with the pose-dependent clothing term) and keypoints, all translation-removed."""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np
import torch

# (identity index, canonical offsets (V, 3), poses (T, 72)) -> per-frame canonical
# offsets (T, V, 3) with the pose-dependent clothing term included
PoseOffsetsFn = Callable[[int, torch.Tensor, torch.Tensor], torch.Tensor]


class BodyLike(Protocol):
    faces: torch.Tensor
    fingerprint: str

    @property
    def num_vertices(self) -> int: ...

    def __call__(self, betas, pose, transl=None, offsets=None): ...


def seed_for(*keys: int) -> int:
    """A well-mixed 63-bit seed from a tuple of ints (seed, epoch, index, ...)."""
    return int(np.random.SeedSequence([int(k) & 0xFFFFFFFF for k in keys]).generate_state(2, np.uint64)[0] >> 1)


@torch.no_grad()
def pose_window(
    body: BodyLike,
    pose_offsets_fn: PoseOffsetsFn,
    identity: int,
    betas: torch.Tensor,
    offsets: torch.Tensor,
    poses: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """betas (10,), offsets (V, 3) canonical, poses (T, 72) -> dict of (T, ...) tensors.

    No translation is applied: the meshes are in the frame of the input points
    (`v_posed - transl`, PROTOCOL.md); add `trans` to place them in the world.
    """
    T = poses.shape[0]
    offsets_t = pose_offsets_fn(identity, offsets, poses)  # (T, V, 3)
    if tuple(offsets_t.shape) != (T, *offsets.shape):
        raise ValueError(f"pose offsets are {tuple(offsets_t.shape)}, expected {(T, *offsets.shape)}")
    betas_t = betas[None].expand(T, -1)
    naked = body(betas=betas_t, pose=poses)
    clothed = body(betas=betas_t, pose=poses, offsets=offsets_t)
    return {
        "vertices_naked": naked.vertices,
        "vertices_clothed": clothed.vertices,
        "offsets": offsets_t,
        "keypoints": naked.keypoints,
    }
