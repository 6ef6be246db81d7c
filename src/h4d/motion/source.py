"""`SourceMotion`: what every motion reader returns, before retargeting to SMPL."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from h4d.errors import InputError


@dataclass
class SourceMotion:
    """A skeleton animation in metres, Y up.

    joint_names: J names; parents: (J,) index of each joint's parent (-1 for the root,
    parents come before children); offsets: (J, 3) rest offset of each joint from its
    parent in the parent's frame (metres). rotations: (T, J, 3, 3) local rotations, so a
    joint's world rotation is G_j = G_parent @ R_j and its position is
    p_j = p_parent + G_parent @ offset_j. root_translation: (T, 3) world position of the root.
    reference: (J, 3, 3) local rotations of the skeleton's T-pose-like reference pose
    (identity where the rest offsets already are that pose), the pose retargeting measures
    motion against. reference_kind: "tpose" when the reference is known to be a T-pose
    (an added T-pose frame, one the user named), "rest" when it is just the skeleton's
    zero-rotation pose (retargeting then checks it and infers the alignment if need be).
    smpl_native: the skeleton is SMPL's own 24 joints and `rotations` are SMPL poses
    (AMASS, CAPE): retargeting passes them through.
    """

    joint_names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    rotations: np.ndarray
    root_translation: np.ndarray
    fps: float
    path: Path | None
    reference: np.ndarray | None = None
    reference_kind: str = "rest"
    smpl_native: bool = False
    kind: str = "unknown"
    notes: list[str] = field(default_factory=list)
    # Set by `glitches.repair_glitches`: the rotations as read, and the suspect runs found.
    unrepaired: np.ndarray | None = None
    glitches: list = field(default_factory=list)

    def __post_init__(self) -> None:
        j = len(self.joint_names)
        self.parents = np.asarray(self.parents, dtype=np.int64)
        self.offsets = np.asarray(self.offsets, dtype=np.float64)
        self.rotations = np.asarray(self.rotations, dtype=np.float64)
        self.root_translation = np.asarray(self.root_translation, dtype=np.float64)
        if self.reference is None:
            self.reference = np.broadcast_to(np.eye(3), (j, 3, 3)).copy()
        self.reference = np.asarray(self.reference, dtype=np.float64)
        problems = []
        if self.parents.shape != (j,):
            problems.append(f"parents has shape {self.parents.shape}, expected ({j},)")
        elif j and (self.parents[0] != -1 or np.any(self.parents[1:] >= np.arange(1, j)) or np.any(self.parents[1:] < 0)):
            problems.append("parents must list the root first and every parent before its children")
        if self.offsets.shape != (j, 3):
            problems.append(f"offsets has shape {self.offsets.shape}, expected ({j}, 3)")
        if self.rotations.ndim != 4 or self.rotations.shape[1:] != (j, 3, 3):
            problems.append(f"rotations has shape {self.rotations.shape}, expected (T, {j}, 3, 3)")
        elif self.rotations.shape[0] == 0:
            problems.append("no frames")
        elif self.root_translation.shape != (self.rotations.shape[0], 3):
            problems.append(f"root_translation has shape {self.root_translation.shape}, expected ({self.rotations.shape[0]}, 3)")
        if self.reference.shape != (j, 3, 3):
            problems.append(f"reference has shape {self.reference.shape}, expected ({j}, 3, 3)")
        if not (np.isfinite(self.fps) and self.fps > 0):
            problems.append(f"frame rate {self.fps} is not a positive number")
        if not problems:
            for name, arr in (("offsets", self.offsets), ("rotations", self.rotations),
                              ("root_translation", self.root_translation), ("reference", self.reference)):
                if not np.all(np.isfinite(arr)):
                    problems.append(f"{name} contains NaN or infinite values")
        if problems:
            raise InputError("; ".join(problems), self.path)

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    def index(self, name: str) -> int:
        """Index of a joint by name (case-insensitive)."""
        lookup = {n.lower(): i for i, n in enumerate(self.joint_names)}
        try:
            return lookup[name.lower()]
        except KeyError:
            raise InputError(f"skeleton has no joint {name!r}", self.path) from None
