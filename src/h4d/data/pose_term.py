"""Adapter: the clothing's pose-dependent term (h4d.clothing.pose_term) driven by the
per-identity basis stored in identities.npz (`extra.pose_wrinkle`, `extra.pose_sag`)."""

from __future__ import annotations

import numpy as np
import torch

from h4d.data.store import Identities
from h4d.errors import InputError

CLOTHING_POSE_TERM = "h4d.clothing.pose_term.pose_offsets"


class ClothingPoseTerm:
    def __init__(self, identities: Identities, body):
        missing = [k for k in ("pose_wrinkle", "pose_sag") if k not in identities.extras]
        if missing:
            raise InputError(f"identities.npz lacks the pose-term basis {['extra.' + k for k in missing]}")
        self.wrinkle = identities.extras["pose_wrinkle"]  # (I, V, 8, 3)
        self.sag = identities.extras["pose_sag"]  # (I, V)
        self.weights = body.weights.detach().cpu().numpy().astype(np.float32)  # (V, 24)

    def __call__(self, identity: int, offsets: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        from h4d.clothing.pose_term import PoseTermBasis, pose_offsets

        basis = PoseTermBasis(self.wrinkle[identity], self.sag[identity], self.weights)
        return pose_offsets(offsets, poses, basis)
