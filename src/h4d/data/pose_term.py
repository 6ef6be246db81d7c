"""Adapter: the clothing's pose-dependent term (h4d.clothing.pose_term) driven by the
per-identity basis stored in identities.npz: every field F of `PoseTermBasis` is the
ragged extra `pose_basis.F` (concatenated rows + per-identity row offsets)."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from h4d.data.store import Identities
from h4d.errors import InputError

CLOTHING_POSE_TERM = "h4d.clothing.pose_term.pose_offsets"


PREFIX = "pose_basis."


def basis_extras(bases: list) -> dict[str, list[np.ndarray]]:
    """Per-identity PoseTermBasis objects -> the ragged extras stored with the identities."""
    names = [f.name for f in dataclasses.fields(bases[0])]
    return {PREFIX + n: [np.asarray(getattr(b, n)) for b in bases] for n in names}


class ClothingPoseTerm:
    def __init__(self, identities: Identities, body=None):
        from h4d.clothing.pose_term import PoseTermBasis

        names = [f.name for f in dataclasses.fields(PoseTermBasis)]
        missing = [PREFIX + n for n in names if PREFIX + n not in identities.extras]
        if missing:
            raise InputError(f"identities.npz lacks the pose-term basis {missing}")
        self.bases = [PoseTermBasis(**{n: _plain(identities.extras[PREFIX + n][i]) for n in names})
                      for i in range(len(identities))]

    def __call__(self, identity: int, offsets: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        from h4d.clothing.pose_term import pose_offsets

        return pose_offsets(offsets, poses, self.bases[identity])


def _plain(a):
    """0-d arrays back to Python scalars (e.g. num_vertices)."""
    return a.item() if isinstance(a, np.generic) or (isinstance(a, np.ndarray) and a.ndim == 0) else a
