"""`SourceMotion`: what every motion reader returns, before retargeting to SMPL."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from h4d.errors import InputError


# Sizes no capture has: every reader's output is held to them, so that nonsense values are
# refused here instead of failing later in an SVD or an allocation.
MAX_TRANSLATION_M = 10_000.0  # a root 10 km from the origin: not metres
MAX_OFFSET_M = 10.0  # a bone 10 m long: not a person in metres
ROTATION_TOLERANCE = 1e-3  # |R^T R - I| of a rotation matrix read from a file


def _magnitude_problems(motion: "SourceMotion") -> list[str]:
    problems = []
    if motion.root_translation.size and np.abs(motion.root_translation).max() > MAX_TRANSLATION_M:
        frame = int(np.abs(motion.root_translation).max(axis=1).argmax())
        problems.append(
            f"frame {frame}: the root is {np.abs(motion.root_translation).max():.3g} m from the origin "
            f"(at most {MAX_TRANSLATION_M:g} m): not metres"
        )
    lengths = np.linalg.norm(motion.offsets, axis=-1)
    if lengths.size and lengths.max() > MAX_OFFSET_M:
        joint = motion.joint_names[int(lengths.argmax())]
        problems.append(
            f"joint {joint!r} is {lengths.max():.3g} m from its parent (at most {MAX_OFFSET_M:g} m): "
            "not a person in metres"
        )
    for name, r in (("rotations", motion.rotations), ("reference", motion.reference)):
        error = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-1, -2))
        if error.size and error.max() > ROTATION_TOLERANCE:
            where = np.unravel_index(int(error.argmax()), error.shape)
            joint = motion.joint_names[int(where[-1])]
            frame = f"frame {int(where[0])}, " if r.ndim == 4 else ""
            problems.append(f"{name}: {frame}joint {joint!r} is not a rotation (|R^T R - I| = {error.max():.3g})")
    return problems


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
        elif j and (
            self.parents[0] != -1 or np.any(self.parents[1:] >= np.arange(1, j)) or np.any(self.parents[1:] < 0)
        ):
            problems.append("parents must list the root first and every parent before its children")
        if self.offsets.shape != (j, 3):
            problems.append(f"offsets has shape {self.offsets.shape}, expected ({j}, 3)")
        if self.rotations.ndim != 4 or self.rotations.shape[1:] != (j, 3, 3):
            problems.append(f"rotations has shape {self.rotations.shape}, expected (T, {j}, 3, 3)")
        elif self.rotations.shape[0] == 0:
            problems.append("no frames")
        elif self.root_translation.shape != (self.rotations.shape[0], 3):
            problems.append(
                f"root_translation has shape {self.root_translation.shape}, expected ({self.rotations.shape[0]}, 3)"
            )
        if self.reference.shape != (j, 3, 3):
            problems.append(f"reference has shape {self.reference.shape}, expected ({j}, 3, 3)")
        if not (np.isfinite(self.fps) and self.fps > 0):
            problems.append(f"frame rate {self.fps} is not a positive number")
        if not problems:
            for name, arr in (
                ("offsets", self.offsets),
                ("rotations", self.rotations),
                ("root_translation", self.root_translation),
                ("reference", self.reference),
            ):
                if not np.all(np.isfinite(arr)):
                    problems.append(f"{name} contains NaN or infinite values")
        if not problems:
            problems += _magnitude_problems(self)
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
