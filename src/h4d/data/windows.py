"""30-frame windows: the training set (every start after frame 15, stride 1), the
validation slice, and the evaluation windows drawn once with a fixed seed (PROTOCOL.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

WINDOW = 30
FIRST_START = 15  # training windows skip the first 15 frames of a clip (PROTOCOL.md)

# Evaluation sets: which motions are paired with which identities, and how many windows.
# The 100-window tasks use the first 100 of the set's 200 windows (a seeded random subset),
# so every window needs stored points only once.
EVAL_SETS = {
    "test": ("test", "train", 200),  # main evaluation: unseen motions, seen identities
    "test_id": ("test", "test", 200),  # unseen motions on held-out identities
    # PROTOCOL's novel task scores "all" windows: taken non-overlapping (starts 15, 45, ...),
    # so every novel frame is scored once and the stored points stay small
    "novel": ("novel", "train", None),
}
NOISE_SIGMAS_MM = (0, 5, 10, 20, 30)


@dataclass
class EvalSet:
    name: str
    windows: np.ndarray  # (W, 3) int64: clip index, start frame, identity index
    completion_observed: np.ndarray  # (min(W,100), 30) bool: 15 observed frames per window
    retarget_pairs: np.ndarray  # (P, 2) int64: window A (identity), window B (motion)
    tasks: dict[str, list[int]] = field(default_factory=dict)  # task -> [first, last) windows


def clip_starts(num_frames: int, stride: int = 1, first: int = FIRST_START) -> np.ndarray:
    """Start frames of the 30-frame windows of a clip with `num_frames` frames."""
    if num_frames < first + WINDOW:
        return np.zeros(0, dtype=np.int64)
    return np.arange(first, num_frames - WINDOW + 1, stride, dtype=np.int64)


def enumerate_windows(clip_lengths: list[int], clip_ids: list[int], stride: int = 1) -> np.ndarray:
    """(N, 2) int64 [clip index, start] for the given clips."""
    parts = [np.stack([np.full(len(s), c), s], 1) for c in clip_ids if len(s := clip_starts(clip_lengths[c], stride))]
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros((0, 2), np.int64)


def split_validation(train: np.ndarray, n_val: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Draw `n_val` validation windows from `train` and drop every training window that
    shares a frame with one, so validation frames are never trained on."""
    if n_val <= 0 or len(train) == 0:
        return train, train[:0]
    val = train[np.sort(rng.choice(len(train), size=min(n_val, len(train)), replace=False))]
    keep = np.ones(len(train), dtype=bool)
    for clip, start in val:
        keep &= ~((train[:, 0] == clip) & (np.abs(train[:, 1] - start) < WINDOW))
    return train[keep], val


def draw_eval_set(
    name: str, pool: np.ndarray, identity_ids: np.ndarray, count: int | None, rng: np.random.Generator
) -> EvalSet:
    """Pair windows of `pool` (N, 2) with identities and fix each task's inputs."""
    if count is not None and len(pool) > count:
        pool = pool[rng.choice(len(pool), size=count, replace=False)]
    n = len(pool)
    identities = rng.choice(identity_ids, size=n) if n else np.zeros(0, np.int64)
    windows = np.concatenate([pool, identities[:, None]], 1).astype(np.int64) if n else np.zeros((0, 3), np.int64)
    n_small = min(n, 100)
    observed = np.zeros((n_small, WINDOW), dtype=bool)
    for i in range(n_small):
        observed[i, rng.choice(WINDOW, size=WINDOW // 2, replace=False)] = True
    pairs = _retarget_pairs(windows, n_small, rng)
    tasks = {
        "reconstruction": [0, n],
        "recovery": [0, n],
        "temporal_completion": [0, n_small],
        "future_prediction": [0, n_small],
        "spatial_completion": [0, n_small],
        "noise_robustness": [0, min(n, 50)],
    }
    return EvalSet(name, windows, observed, pairs, tasks)


def _retarget_pairs(windows: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Pairs (A, B) of windows with different identities and different clips where possible."""
    n = len(windows)
    pairs = []
    for a in range(count):
        ok = np.flatnonzero((windows[:, 2] != windows[a, 2]) & (windows[:, 0] != windows[a, 0]))
        if len(ok) == 0:
            ok = np.flatnonzero(np.arange(n) != a)
        if len(ok):
            pairs.append((a, int(rng.choice(ok))))
    return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
