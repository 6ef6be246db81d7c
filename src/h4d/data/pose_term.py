"""The dataset's binding of the clothing's pose-dependent term (the math is
h4d.clothing.pose_term, and only there): the callable type posing takes, the per-identity
basis stored in identities.npz (every field F of `PoseTermBasis` is the ragged extra
`pose_basis.F`), and the lookup of the term a dataset was built with by its manifest name."""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import torch

from h4d.clothing.pose_term import POSE_TERM_NAME as CLOTHING_POSE_TERM  # the name manifests record
from h4d.data.store import Identities
from h4d.errors import InputError

# (identity index, canonical offsets (V, 3), poses (T, 72)) -> per-frame canonical
# offsets (T, V, 3) with the pose-dependent clothing term included
PoseOffsetsFn = Callable[[int, torch.Tensor, torch.Tensor], torch.Tensor]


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
        self.bases = [
            PoseTermBasis(**{n: _plain(identities.extras[PREFIX + n][i]) for n in names})
            for i in range(len(identities))
        ]

    def __call__(self, identity: int, offsets: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        from h4d.clothing.pose_term import pose_offsets

        return pose_offsets(offsets, poses, self.bases[identity])


def _plain(a):
    """0-d arrays back to Python scalars (e.g. num_vertices)."""
    return a.item() if isinstance(a, np.generic) or (isinstance(a, np.ndarray) and a.ndim == 0) else a


def stored_pose_term(name: str, identities: Identities, body=None) -> PoseOffsetsFn:
    """The pose-dependent clothing term a dataset was built with (its manifest's name),
    driven by the identities' stored basis."""
    if name != CLOTHING_POSE_TERM:
        raise InputError(f"the dataset was built with pose term '{name}'; pass pose_offsets_fn to read it")
    return ClothingPoseTerm(identities, body)
