"""4D reconstruction of a user's sequence: point clouds of any length and size per frame ->
clothed and naked mesh sequences in the world, the codes of every window, the translation.

    rec = reconstruct(model, frames)                                  # feed-forward
    rec = reconstruct(model, frames, refine=FitConfig.fast())         # + auto-decoding
    rec = reconstruct(model, frames, observed=mask, refine=FitConfig()) # completion / prediction

Frames marked unobserved (or None) are decoded from the codes but never looked at: the
encoder sees the nearest observed frame in their place, the fit ignores them, and their
translation is interpolated from the observed frames' (held beyond the first / last).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from h4d.apps.sequences import blend, blend_weights, plan_windows, window_frames
from h4d.apps.translation import (
    ENCODE_PASSES,
    cameras_surround,
    point_centres,
    seen_surface_centroids,
    surface_centroids,
    viewpoint_array,
)
from h4d.errors import InputError
from h4d.fit.autodecode import FitConfig, FitResult, fit_codes
from h4d.fit.observations import Observations
from h4d.model.h4d import H4D, Codes


@dataclass
class WindowResult:
    start: int
    codes: Codes
    translation: np.ndarray  # (W, 3) world translation of each frame of the window
    vertices_clothed: np.ndarray  # (W, V, 3) in the network's frame (translation removed)
    vertices_naked: np.ndarray  # (W, V, 3)
    keypoints: np.ndarray  # (W, 45, 3)
    poses: np.ndarray  # (W, 72)
    fit: FitResult | None = None
    # the encoder's answer the fit started from (a fit from the encoder only): what the
    # same call without `refine` returns, so a comparison needs no second encoding
    feed_forward: WindowResult | None = None


@dataclass
class Reconstruction:
    windows: list[WindowResult]
    translation: np.ndarray  # (T, 3)
    vertices_clothed: np.ndarray  # (T, V, 3) world (translation added)
    vertices_naked: np.ndarray  # (T, V, 3) world
    keypoints: np.ndarray  # (T, 45, 3) world
    poses: np.ndarray  # (T, 72) of the window with the larger blend weight
    betas: np.ndarray  # (T, 10) idem
    faces: np.ndarray  # (F, 3)
    observed: np.ndarray  # (T,) bool
    extra: dict = field(default_factory=dict)
    feed_forward: Reconstruction | None = None  # the windows' `feed_forward`, assembled the same way

    @property
    def num_frames(self) -> int:
        return len(self.translation)

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything as plain arrays (what `save` writes), codes stacked per window."""
        out = {
            name: getattr(self, name)
            for name in (
                "translation",
                "vertices_clothed",
                "vertices_naked",
                "keypoints",
                "poses",
                "betas",
                "faces",
                "observed",
            )
        }
        out["window_starts"] = np.array([w.start for w in self.windows], np.int64)
        for name in ("c_s", "c_p", "c_m", "c_a"):
            out[name] = np.concatenate([getattr(w.codes, name).numpy() for w in self.windows])
        return out

    def save(self, path) -> None:
        from h4d.io import save_npz_atomic

        save_npz_atomic(path, **self.arrays())


def resample_points(points: np.ndarray, count: int, generator: np.random.Generator) -> np.ndarray:
    """(N, 3) -> (count, 3): a random subset, or with repeats when N < count."""
    replace = len(points) < count
    return points[generator.choice(len(points), count, replace=replace)]


def fill_missing(frames: list, observed: np.ndarray) -> list[np.ndarray]:
    """Each unobserved frame replaced by the nearest observed one in time (the encoder
    needs points in every frame)."""
    idx = np.flatnonzero(observed)
    return [frames[t] if observed[t] else frames[int(idx[np.abs(idx - t).argmin()])] for t in range(len(frames))]


def interpolate_translation(centres: np.ndarray, observed: np.ndarray) -> np.ndarray:
    idx = np.flatnonzero(observed)
    t = np.arange(len(centres))
    return np.stack([np.interp(t, idx, centres[idx, k]) for k in range(3)], axis=1)


@torch.no_grad()
def _decode(model: H4D, codes: Codes, stage: int) -> tuple[torch.Tensor, ...]:
    decoded = model.decode(codes, stage=stage)
    clothed = decoded.vertices_clothed if decoded.vertices_clothed is not None else decoded.vertices_naked
    return clothed[0], decoded.vertices_naked[0], decoded.keypoints[0], decoded.poses[0]


def reconstruct_window(
    model: H4D,
    frames: list[np.ndarray],
    observed: np.ndarray,
    stage: int,
    refine: FitConfig | None = None,
    partial: bool = False,
    n_points: int = 1024,
    seed: int = 0,
    known_translation: np.ndarray | None = None,
    init: str = "encoder",
    progress: bool = False,
    viewpoints: np.ndarray | None = None,
) -> WindowResult:
    """One window of model.config.num_frames frames (world points; observed (W,) bool).

    `known_translation` (W, 3) skips the estimate (the benchmark's "true centring").
    `init`: the codes a fit starts from: "encoder" (the feed-forward codes), "random"
    (N(0, 0.01), the reference protocol) or "per-frame" (the per-frame body fit of
    h4d.fit.baselines, slerped over unobserved frames and projected onto the LMM: c_s its
    mean β, c_p its frame 0, c_m the LMM coefficients; c_a the encoder's).
    `viewpoints` (W, C, 3): the world positions of the depth cameras that recorded the
    points; the translation is then estimated against the part of the surface they see
    (`seen_surface_centroids`) instead of the whole surface. `partial` or `viewpoints`: the
    points are one-sided, read by the model's estimator for such input if it has one
    (encoder.view_landmarks), except where the cameras surround the person
    (`cameras_surround`: a whole cloud, read by the whole-cloud estimator)."""
    if viewpoints is not None:
        viewpoints = viewpoint_array(viewpoints, len(frames))
    if init not in ("encoder", "random", "per-frame"):
        raise InputError(f"unknown fit initialisation '{init}' (encoder, random or per-frame)")
    rng = np.random.default_rng(seed)
    frames = fill_missing(frames, observed)
    frame_centres = point_centres(frames)  # (W, 3): the translation's start and the cameras' headings
    faces = model.body.faces
    if known_translation is not None:
        translation, passes = np.asarray(known_translation, np.float64), 1
    else:
        # start from the rest body's centroid: the mean of a frame's points sits near it
        rest = surface_centroids(model.body.v_template, faces).numpy()
        centres = interpolate_translation(frame_centres, observed)
        translation, passes = centres - rest, ENCODE_PASSES
    sampled = [resample_points(np.asarray(f, np.float32), n_points, rng) for f in frames]
    codes, landmarks = None, None
    # one-sided input is read by the model's estimator for it, unless the cameras surround the
    # person: then the points are a whole cloud (the soles and crown aside)
    one_sided = partial or viewpoints is not None
    if viewpoints is not None and cameras_surround(frame_centres, viewpoints):
        one_sided = False
    for _ in range(passes if init != "random" or refine is None else 0):
        points = torch.from_numpy(np.stack([p - t for p, t in zip(sampled, translation)]).astype(np.float32))
        with torch.no_grad():
            # a landmark encoder's fit does not depend on the centring: computed once, reused
            codes, landmarks = model.encode_with_landmarks(points[None], landmarks, one_sided)
        if known_translation is None:
            translation = centres - _centroids(_decode(model, codes, stage)[0], faces, viewpoints, translation)
    result, feed_forward = None, None
    if refine is not None and codes is not None:
        arrays = (x.numpy() for x in _decode(model, codes, stage))
        feed_forward = WindowResult(0, codes, translation.astype(np.float32), *arrays)
    if refine is not None:
        local = [np.asarray(f, np.float64) - t for f, t in zip(frames, translation)]
        anchors = {}
        if refine.landmark_weight > 0 and landmarks is not None and landmarks.marks is not None:
            # the fit keeps the body on the encoder's landmarks (h4d.fit.autodecode.landmark_term)
            anchors = {"landmarks": landmarks.marks[0].numpy(), "landmark_weights": landmarks.weights[0].numpy()}
        obs = Observations(local, observed, partial, **anchors)
        if init == "per-frame":
            codes = per_frame_codes(model, obs, codes, seed)
        result = fit_codes(model, obs, refine, init=None if init == "random" else codes, progress=progress)
        codes = result.codes
        if result.translation is not None:  # the fit moved every frame: keep its offset
            translation = translation + result.translation.double().numpy()
        elif known_translation is None and (viewpoints is not None or not partial):
            # (a partial view's mean is the centroid of the part seen: without the cameras, keep the estimate)
            translation = centres - _centroids(_decode(model, codes, stage)[0], faces, viewpoints, translation)
    clothed, naked, keypoints, poses = (x.numpy() for x in _decode(model, codes, stage))
    return WindowResult(
        0, codes, translation.astype(np.float32), clothed, naked, keypoints, poses, result, feed_forward
    )


def _centroids(
    clothed: torch.Tensor, faces: torch.Tensor, viewpoints: np.ndarray | None, translation: np.ndarray
) -> np.ndarray:
    """(W, 3) where the window's points should average to on the decoded surfaces (network
    frame): the whole surface's centroid, or with world `viewpoints` the seen part's (the
    cameras moved into the network frame by the current translation estimate)."""
    if viewpoints is None:
        return surface_centroids(clothed, faces).double().numpy()
    return seen_surface_centroids(clothed, faces, viewpoints - translation[:, None]).numpy()


def per_frame_codes(
    model: H4D, observations: Observations, encoded: Codes, seed: int = 0, iterations: int = 200
) -> Codes:
    """Codes from the per-frame body fit (see `reconstruct_window`'s init="per-frame")."""
    from h4d.body.rotations import canonical_window
    from h4d.fit.baselines import fit_per_frame, interpolate_poses

    fit = fit_per_frame(model.body, observations, iterations=iterations, seed=seed)
    poses = canonical_window(interpolate_poses(fit.poses, observations.observed))
    betas = np.nanmean(fit.betas, 0)
    if model.lmm is None:
        c_p, c_m = torch.as_tensor(poses[:1]), encoded.c_m
    else:
        c_p, c_m = model.lmm.project(torch.as_tensor(poses, dtype=torch.float32)[None])
    return Codes(torch.as_tensor(betas, dtype=torch.float32)[None], c_p.float(), c_m.float(), encoded.c_a)


def reconstruct(
    model: H4D,
    frames: list,
    observed: np.ndarray | None = None,
    stage: int | None = None,
    refine: FitConfig | None = None,
    partial: bool = False,
    overlap: int = 10,
    n_points: int | None = None,
    seed: int = 0,
    known_translation: np.ndarray | None = None,
    init: str = "encoder",
    progress: bool = True,
    viewpoints: np.ndarray | None = None,
) -> Reconstruction:
    """A whole sequence (T frames of world points, None where missing): windows planned by
    h4d.apps.sequences, each reconstructed, the per-frame outputs cross-faded at the seams.
    `viewpoints` (T, C, 3), or a list with None for frames no camera recorded: world positions
    of the depth cameras that recorded each frame (`reconstruct_window`, `viewpoint_array`)."""
    from tqdm import tqdm

    num_frames = len(frames)
    if observed is None:
        observed = np.array([f is not None for f in frames])
    observed = np.asarray(observed, bool) & np.array([f is not None for f in frames])
    if observed.shape != (num_frames,) or not observed.any():
        raise InputError(f"need an observation mask of {num_frames} frames with at least one observed")
    stage = stage or (2 if model.motion_comp is not None or model.shape_comp is not None else 1)
    n_points = n_points or 1024
    window = model.config.num_frames
    starts = plan_windows(num_frames, window, overlap)
    # frames never seen by any window's fit still need points for the encoder
    filled = fill_missing(frames, observed)
    if viewpoints is not None:
        viewpoints = viewpoint_array(viewpoints, num_frames)
    results = []
    for start in tqdm(starts, desc="windows", unit="window", disable=not progress or len(starts) == 1, leave=False):
        chosen, real = window_frames(filled, start, window)
        cameras = None if viewpoints is None else np.stack(window_frames(list(viewpoints), start, window)[0])
        seen = np.zeros(window, bool)
        seen[: real.sum()] = observed[start : start + window]
        if not seen.any():  # a window of unobserved frames only: look at its nearest observed frame
            nearest = int(np.flatnonzero(observed)[np.abs(np.flatnonzero(observed) - start).argmin()])
            chosen, seen = [filled[nearest]] * window, np.eye(window, dtype=bool)[0]
            cameras = None if viewpoints is None else np.repeat(viewpoints[nearest : nearest + 1], window, 0)
        known = None
        if known_translation is not None:
            known, _ = window_frames(list(np.asarray(known_translation)), start, window)
            known = np.stack(known)
        result = reconstruct_window(
            model,
            chosen,
            seen,
            stage,
            refine,
            partial,
            n_points,
            seed + start,
            known,
            init,
            progress=progress,
            viewpoints=cameras,
        )
        result.start = start
        if result.feed_forward is not None:
            result.feed_forward.start = start
        results.append(result)
    rec = _assemble(model, results, starts, num_frames, observed)
    if all(r.feed_forward is not None for r in results):
        rec.feed_forward = _assemble(model, [r.feed_forward for r in results], starts, num_frames, observed)
    return rec


def _assemble(
    model: H4D, results: list[WindowResult], starts: list[int], num_frames: int, observed: np.ndarray
) -> Reconstruction:
    """The windows' outputs as one sequence: cross-faded at the seams, poses and β from the
    window with the larger blend weight."""
    window = model.config.num_frames
    pick = blend_weights(starts, num_frames, window).argmax(0)  # the window owning each frame's pose

    def take(name):  # noqa: E306
        return np.stack([getattr(results[pick[t]], name)[t - starts[pick[t]]] for t in range(num_frames)])

    translation = blend([r.translation for r in results], starts, num_frames, window)
    clothed = blend([r.vertices_clothed + r.translation[:, None] for r in results], starts, num_frames, window)
    naked = blend([r.vertices_naked + r.translation[:, None] for r in results], starts, num_frames, window)
    keypoints = blend([r.keypoints + r.translation[:, None] for r in results], starts, num_frames, window)
    betas = np.stack([results[pick[t]].codes.c_s[0].numpy() for t in range(num_frames)])
    return Reconstruction(
        results, translation, clothed, naked, keypoints, take("poses"), betas, model.body.faces.numpy(), observed
    )
