"""What a fit sees: a point cloud per frame (any size), which frames are observed, and
whether the points cover the whole surface or only the side a camera saw."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h4d.errors import InputError


@dataclass
class Observations:
    frames: list[np.ndarray]  # T arrays (N_t, 3), metres, in the model's frame (translation removed)
    observed: np.ndarray  # (T,) bool: frames the fit may look at (completion / prediction masks)
    partial: bool = False  # one-sided input (depth): fit only observed-point -> surface
    # the encoder's estimated landmarks of every frame (T, L, 3), in any per-frame placement
    # (a fit compares each frame's set about its mean), and their weights (T, L) > 0
    landmarks: np.ndarray | None = None
    landmark_weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.observed = np.asarray(self.observed, dtype=bool)
        if self.observed.shape != (len(self.frames),):
            raise InputError(f"observation mask {self.observed.shape} does not match {len(self.frames)} frames")
        if not self.observed.any():
            raise InputError("no frame is observed: a fit needs at least one")
        checked = []
        for t, points in enumerate(self.frames):
            points = np.asarray(points, dtype=np.float64)
            if self.observed[t]:
                if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
                    raise InputError(f"observed frame {t}: points must be (N > 0, 3), got {points.shape}")
                if not np.isfinite(points).all():
                    raise InputError(f"observed frame {t}: points contain NaN or infinite values")
            checked.append(points)
        self.frames = checked
        if (self.landmarks is None) != (self.landmark_weights is None):
            raise InputError("landmarks and landmark_weights come together")
        if self.landmarks is not None:
            self.landmarks = np.asarray(self.landmarks, np.float64)
            self.landmark_weights = np.asarray(self.landmark_weights, np.float64)
            count = len(self.frames)
            if self.landmarks.ndim != 3 or self.landmarks.shape[::2] != (count, 3):
                raise InputError(f"landmarks must be ({count}, L, 3), got {self.landmarks.shape}")
            if self.landmark_weights.shape != self.landmarks.shape[:2]:
                raise InputError(f"landmark weights {self.landmark_weights.shape} do not match {self.landmarks.shape}")
            if not (np.isfinite(self.landmarks).all() and (self.landmark_weights > 0).all()):
                raise InputError("landmarks must be finite and their weights positive")

    @property
    def num_frames(self) -> int:
        return len(self.frames)

    @property
    def observed_frames(self) -> list[int]:
        return np.flatnonzero(self.observed).tolist()

    @classmethod
    def full(cls, points: np.ndarray, partial: bool = False) -> "Observations":
        """Every frame of a (T, N, 3) array observed."""
        points = np.asarray(points)
        return cls(list(points), np.ones(len(points), bool), partial)

    def masked(self, observed: np.ndarray) -> "Observations":
        """The same points with another mask (e.g. completion's 15 observed frames)."""
        return Observations(
            self.frames, np.asarray(observed, bool), self.partial, self.landmarks, self.landmark_weights
        )

    def subsampled(self, count: int | None, seed: int = 0) -> "Observations":
        """At most `count` points per observed frame (a seeded random subset; None keeps all)."""
        if count is None:
            return self
        rng = np.random.default_rng(seed)
        frames = [
            f if (not o or len(f) <= count) else f[rng.choice(len(f), count, replace=False)]
            for f, o in zip(self.frames, self.observed)
        ]
        return Observations(frames, self.observed, self.partial, self.landmarks, self.landmark_weights)
