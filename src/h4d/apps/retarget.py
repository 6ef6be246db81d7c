"""Motion retargeting by swapping codes (the paper, Sec. 4.3): the identity's c_s and its
c_a for Shape-Comp (body and clothing), the motion's c_p, c_m and its c_a for the LMM and
Motion-Comp (how it moves).

    codes, shape_aux = swap_codes(identity_codes, motion_codes)
    decoded = model.decode(codes, stage=2, shape_aux=shape_aux)
"""

from __future__ import annotations

import numpy as np
import torch

from h4d.apps.reconstruct import Reconstruction, WindowResult, reconstruct
from h4d.apps.sequences import blend
from h4d.errors import InputError
from h4d.model.h4d import H4D, Codes


def swap_codes(identity: Codes, motion: Codes) -> tuple[Codes, torch.Tensor]:
    """-> (codes for the decoder, the auxiliary code for Shape-Comp)."""
    if identity.c_s.shape[0] != motion.c_s.shape[0]:
        raise InputError(f"retargeting pairs {identity.c_s.shape[0]} identities with {motion.c_s.shape[0]} motions")
    return Codes(identity.c_s, motion.c_p, motion.c_m, motion.c_a), identity.c_a


@torch.no_grad()
def retarget(
    model: H4D,
    identity_frames: list[np.ndarray],
    motion_frames: list[np.ndarray],
    overlap: int = 10,
    n_points: int | None = None,
    seed: int = 0,
    progress: bool = True,
) -> Reconstruction:
    """The identity (its first window of frames) moving as the motion sequence (any length),
    placed on the motion's estimated translation."""
    identity = (
        reconstruct(model, identity_frames[: model.config.num_frames], n_points=n_points, seed=seed, progress=False)
        .windows[0]
        .codes
    )
    motion = reconstruct(model, motion_frames, overlap=overlap, n_points=n_points, seed=seed, progress=progress)
    windows = []
    for w in motion.windows:
        codes, shape_aux = swap_codes(identity, w.codes)
        d = model.decode(codes, stage=2, shape_aux=shape_aux)
        clothed = d.vertices_clothed if d.vertices_clothed is not None else d.vertices_naked
        windows.append(
            WindowResult(
                w.start,
                codes,
                w.translation,
                clothed[0].numpy(),
                d.vertices_naked[0].numpy(),
                d.keypoints[0].numpy(),
                d.poses[0].numpy(),
            )
        )
    starts, frames = [w.start for w in windows], motion.num_frames
    window = model.config.num_frames
    return Reconstruction(
        windows,
        motion.translation,
        blend([w.vertices_clothed + w.translation[:, None] for w in windows], starts, frames, window),
        blend([w.vertices_naked + w.translation[:, None] for w in windows], starts, frames, window),
        blend([w.keypoints + w.translation[:, None] for w in windows], starts, frames, window),
        motion.poses,
        np.repeat(identity.c_s.numpy(), frames, 0),
        motion.faces,
        motion.observed,
    )
