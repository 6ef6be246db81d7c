"""The Python API: the applications of the CLI as functions (the CLI loads its models, frames
and refinement schedules through `load_model`, `load_frames` and `refine_config`).

    import h4d
    model = h4d.load_model()                      # the shipped model (package data)
    result = h4d.reconstruct("scans/", model)     # a folder of .ply/.obj/.npy/.npz frames, or a list of (N, 3) arrays
    result.vertices_clothed                       # (T, V, 3) metres, world frame
    codes = model.encode(points)                  # points: (T, N, 3) one window
    bodies = model.decode(codes)                  # vertices_clothed (1, T, V, 3), joints, poses, ...

Every function takes frames as a folder (read with `h4d.data.user_frames`) or as a list of
(N, 3) arrays in metres, Y up (None where a frame is missing); frames that cannot be a person
(too few points, the wrong unit) become missing frames with a warning, as in the CLI.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from h4d.apps.reconstruct import Reconstruction
from h4d.errors import InputError
from h4d.model.h4d import H4D, Codes, Decoded

Frames = str | Path | Sequence[np.ndarray | None]
REFINE = ("none", "fast", "reference")


@dataclass
class Model:
    """A trained H4D network with what it was trained with: `network` (the torch module, in
    eval mode), the decoder `stage` it is scored with (1: LMM body; 2: with the compensation
    networks), `n_points` per frame it reads, and the `checkpoint` it came from."""

    network: H4D
    stage: int
    n_points: int
    checkpoint: Path

    @property
    def num_frames(self) -> int:
        """Frames per window (30)."""
        return int(self.network.config.num_frames)

    def encode(self, points: np.ndarray | torch.Tensor, one_sided: bool = False) -> Codes:
        """One window of points (T, N, 3) (or a batch (B, T, N, 3)), metres, centred per window
        as the network was trained -> Codes (c_s (B, 10), c_p (B, 72), c_m, c_a). `one_sided`:
        the points are what depth cameras see (one side of the person): read by the model's
        estimator for such input, if it has one."""
        points = torch.as_tensor(np.asarray(points, np.float32))
        if points.ndim == 3:
            points = points[None]
        if points.ndim != 4 or points.shape[1] != self.num_frames or points.shape[-1] != 3:
            raise InputError(
                f"points must be ({self.num_frames}, N, 3) or (B, {self.num_frames}, N, 3), got {tuple(points.shape)}"
            )
        with torch.no_grad():
            return self.network.encode(points, one_sided=one_sided)

    def decode(self, codes: Codes, stage: int | None = None) -> Decoded:
        """Codes -> the decoded bodies of the window (vertices_naked, vertices_clothed (B, T, V, 3),
        poses, keypoints; see h4d.model.h4d.Decoded), with this model's stage by default."""
        with torch.no_grad():
            return self.network.decode(codes, stage=stage or self.stage)


def load_model(checkpoint: str | Path | None = None, device: str = "cpu") -> Model:
    """The shipped model (`h4d.paths.shipped_checkpoint()`, package data) or a checkpoint
    file; a missing one is an error with the fix."""
    from h4d.model.checkpoint import load_trained_model
    from h4d.paths import shipped_checkpoint

    path = Path(checkpoint) if checkpoint is not None else shipped_checkpoint()
    if path is None:
        raise InputError(
            "no shipped model found in this h4d install (h4d/model/assets/h4d-cpu.pt); reinstall h4d "
            "or pass a checkpoint file"
        )
    network, stage, payload = load_trained_model(path, device)  # a missing or foreign file: CheckpointError
    return Model(network, stage, int(payload["config"]["data"]["n_points"]), path)


def load_frames(frames: Frames, points_per_mesh: int = 8192, seed: int = 0) -> tuple[list, list[str]]:
    """(frames, names): a folder's frame files, or a list of arrays (named frame_0000, ...),
    with every frame that cannot be a person set to None (a warning names it)."""
    from h4d.data.plausibility import screen_frames
    from h4d.data.user_frames import load_frames as read_folder

    if isinstance(frames, (str, Path)):
        folder = Path(frames)
        found, names = read_folder(folder, points_per_mesh, seed)
        return screen_frames(found, names, folder), names
    arrays: list[np.ndarray | None] = [None if f is None else np.asarray(f, np.float64) for f in frames]
    names = [f"frame_{t:04d}" for t in range(len(arrays))]
    for name, a in zip(names, arrays):
        if a is not None and (a.ndim != 2 or a.shape[-1] != 3):
            raise InputError(f"{name}: points must be (N, 3), got {a.shape}")
        if a is not None and not np.isfinite(a).all():
            raise InputError(f"{name}: points contain NaN or infinite values")
    if all(a is None for a in arrays):
        raise InputError("no frames given (every frame is None)")
    return screen_frames(arrays, names), names


def refine_config(refine: str):
    """The auto-decoding schedule of a refine / fit protocol name (None for "none")."""
    from h4d.fit.autodecode import FitConfig

    if refine not in REFINE:
        raise InputError(f"refine must be one of {REFINE}, got {refine!r}")
    # a user's frames have no known centring: the fit also moves each frame (REFERENCE's fit has no translation)
    return {"none": None, "fast": FitConfig.fast(fit_translation=True), "reference": FitConfig(fit_translation=True)}[
        refine
    ]


def reconstruct(
    frames: Frames,
    model: Model | None = None,
    refine: str = "none",
    overlap: int = 10,
    seed: int = 0,
    progress: bool = True,
    one_sided: bool = False,
) -> Reconstruction:
    """4D reconstruction of a whole sequence (any length: 30-frame windows cross-faded at the
    seams). refine: "none" (feed-forward), "fast" or "reference" (auto-decoding from the
    encoder's codes). `one_sided`: the frames show one side of the person (one or a few depth
    cameras' views): read by the model's estimator for such input and fitted as partial points
    (`h4d reconstruct --one-sided`). Returns a Reconstruction (vertices_clothed / vertices_naked
    (T, V, 3), keypoints (T, 45, 3), poses (T, 72), betas (T, 10), translation (T, 3): metres, world)."""
    from h4d.apps.reconstruct import reconstruct as run

    model = model or load_model()
    sequence, _ = load_frames(frames, seed=seed)
    return run(
        model.network,
        sequence,
        stage=model.stage,
        refine=refine_config(refine),
        partial=one_sided,
        overlap=overlap,
        n_points=model.n_points,
        seed=seed,
        progress=progress,
    )


def _check_protocol(protocol: str) -> None:
    if protocol not in ("fast", "reference"):
        raise InputError(f"protocol must be 'fast' or 'reference', got {protocol!r}")


def _autodecode(sequence: list, model: Model, protocol: str, observed, seed: int, progress: bool) -> Reconstruction:
    """Auto-decoding of frames already read and screened by `load_frames`."""
    from h4d.apps.reconstruct import reconstruct as run

    mask = None if observed is None else np.asarray(observed, bool)
    return run(
        model.network,
        sequence,
        observed=mask,
        stage=model.stage,
        refine=refine_config(protocol),
        n_points=model.n_points,
        seed=seed,
        init="encoder" if protocol == "fast" else "random",
        progress=progress,
    )


def autodecode(
    frames: Frames,
    model: Model | None = None,
    protocol: str = "fast",
    observed: Sequence[bool] | None = None,
    seed: int = 0,
    progress: bool = True,
) -> Reconstruction:
    """Auto-decoding (what `h4d fit` runs; `h4d.fit` is the package of the fitting code): the
    codes optimised to the frames (protocol "fast" from the encoder's codes, "reference"
    REFERENCE.md's schedule from random codes); `observed` (T,) marks the frames the fit sees
    (the others are completed: temporal completion)."""
    _check_protocol(protocol)
    model = model or load_model()
    sequence, _ = load_frames(frames, seed=seed)
    return _autodecode(sequence, model, protocol, observed, seed, progress)


def complete(
    frames: Sequence[np.ndarray | None], model: Model | None = None, protocol: str = "fast", seed: int = 0
) -> Reconstruction:
    """Temporal completion: a sequence with None where frames are missing -> every frame."""
    return autodecode(frames, model, protocol, seed=seed)


def predict(
    frames: Frames, future: int, model: Model | None = None, protocol: str = "fast", seed: int = 0
) -> Reconstruction:
    """Future prediction: the given frames and `future` more, inside one window."""
    _check_protocol(protocol)
    model = model or load_model()
    sequence, _ = load_frames(frames, seed=seed)
    if not (isinstance(future, int) and future >= 1) or len(sequence) + future > model.num_frames:
        raise InputError(
            f"{len(sequence)} given + {future} future frames must fit one {model.num_frames}-frame window (future >= 1)"
        )
    return _autodecode(list(sequence) + [None] * future, model, protocol, None, seed, True)


def retarget(
    identity: Frames, motion: Frames, model: Model | None = None, overlap: int = 10, seed: int = 0
) -> Reconstruction:
    """Motion retargeting: the person (shape and clothing) of `identity` doing the motion of
    `motion` (its frames decide the length)."""
    from h4d.apps.retarget import retarget as run

    model = model or load_model()
    who, _ = load_frames(identity, seed=seed)
    how, _ = load_frames(motion, seed=seed)
    return run(model.network, who, how, overlap=overlap, n_points=model.n_points, seed=seed)


def load_motion(path: str | Path, fps: float = 30.0, data: str | Path | None = None):
    """A motion file (BVH, ASF/AMC, AMASS .npz, CAPE folder) or a CMU trial id, retargeted to
    the body's SMPL joints -> a Clip (poses (T, 72) axis-angle radians, trans (T, 3) metres,
    fps, notes)."""
    from h4d.motion.clips import load_clip

    return load_clip(path, data, fps=fps)
