"""The MakeHuman hm08 companion of open-smpl: the full base mesh (19,158 vertices, the
vertex order `.mhclo` garments refer to, helper geometry included) in open-smpl's
canonical T-pose, shaped by the same betas. Used to dress identities without anny.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h4d.body.files import ASSETS, _read_raw
from h4d.errors import InputError

COMPANION_KEYS = ("v_template", "shapedirs", "weights", "f")


@dataclass
class MakehumanBody:
    v_template: np.ndarray  # (M, 3) canonical T-pose, Y up, metres
    shapedirs: np.ndarray  # (M, 3, 10), driven by open-smpl's betas
    weights: np.ndarray  # (M, 24) skinning weights merged to SMPL's joints
    faces: np.ndarray  # (F, 3) triangles of the hm08 mesh
    # open-smpl vertex i = sum_k body_barycentric[i, k] * mh_vertex[body_corner_ids[i, k]]
    body_corner_ids: np.ndarray  # (V, 3)
    body_barycentric: np.ndarray  # (V, 3)

    @classmethod
    def load(cls, body: str | Path = "open-smpl", path: str | Path | None = None) -> "MakehumanBody":
        """`body` names the open-smpl build whose vertices the correspondence refers to."""
        from h4d.body.files import load_body_arrays

        path = Path(path) if path is not None else ASSETS / "open-smpl-makehuman.npz"
        if not path.exists():
            raise InputError("makehuman companion missing; rebuild with `h4d body build`", path)
        raw = _read_raw(path)
        missing = [k for k in COMPANION_KEYS if k not in raw]
        if missing:
            raise InputError(f"makehuman companion is missing key(s) {', '.join(missing)}", path)
        arrays, _ = load_body_arrays(body)
        if "mh_corner_ids" not in arrays:
            raise InputError(f"body '{body}' carries no makehuman correspondence (mh_corner_ids)", path)
        return cls(
            v_template=raw["v_template"].astype(np.float64),
            shapedirs=raw["shapedirs"].astype(np.float64),
            weights=raw["weights"].astype(np.float32),
            faces=raw["f"].astype(np.int64),
            body_corner_ids=arrays["mh_corner_ids"].astype(np.int64),
            body_barycentric=arrays["mh_barycentric"].astype(np.float64),
        )

    def shaped(self, betas: np.ndarray) -> np.ndarray:
        """(10,) or (B, 10) betas -> (M, 3) or (B, M, 3) canonical vertices."""
        betas = np.asarray(betas, dtype=np.float64)
        return self.v_template + np.einsum("mck,...k->...mc", self.shapedirs, betas[..., : self.shapedirs.shape[-1]])

    def to_body(self, mh_values: np.ndarray) -> np.ndarray:
        """Per-hm08-vertex values (M, ...) -> per-open-smpl-vertex values (V, ...)."""
        return np.einsum("vk,vk...->v...", self.body_barycentric, mh_values[self.body_corner_ids])
