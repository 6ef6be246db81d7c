"""The Linear Motion Model: two plain PCAs of per-frame pose changes over a window.

For a window of poses (T, 72), the deltas `pose_t - pose_0` (t = 1..T-1) are split into
the global orientation (3 per frame, 3(T-1) dims) and the body joints (69 per frame,
69(T-1) dims); each part gets its own PCA (no whitening). A motion code c_m is the
concatenation of the two coefficient vectors, and

    pose_0 = c_p,   pose_t = c_p + (c_m_rot PC_rot + mean_rot)_t  (+)  (c_m_body PC_body + mean_body)_t

in axis-angle space (REFERENCE.md, paper Sec. 3.2).

Two options beyond the paper (both off in the `paper` config):
- `whiten`: the coefficients are scaled to unit variance (c_m_k = projection / sqrt(lambda_k)),
  so a regressor's outputs and a direct L2 on c_m weigh every component alike; the
  un-whitened scales run from ~6 down to ~0.5 on CMU, while a fresh head outputs ~0.1.
- `root_relative`: the orientation deltas are log(R_0^T R_t), the root's rotation since
  frame 0 expressed in the frame-0 body's axes, and decode composes R_t = R_0 exp(delta_t).
  World axis-angle differences change when the whole window is turned about the vertical
  axis; these do not, so yaw augmentation and heading changes leave c_m unchanged.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from h4d.errors import InputError
from h4d.io import load_npz, save_npz_atomic

POSE_DIM = 72
ROT_DIM = 3  # global orientation per frame
BODY_DIM = POSE_DIM - ROT_DIM
LMM_FORMAT = 2  # 2 adds `whiten` and `root_relative`; format-1 files load with both off
_CHUNK = 4096  # windows per covariance update: bounds memory for millions of windows


@dataclass
class PCA:
    """Mean, components (K, D) as rows and the full spectrum of explained-variance ratios."""

    mean: np.ndarray  # (D,)
    components: np.ndarray  # (K, D), orthonormal rows
    explained_variance: np.ndarray  # (D,) eigenvalues, descending
    explained_variance_ratio: np.ndarray  # (D,)


def fit_pca(data_chunks, dim: int, num_samples: int, threshold: float, desc: str) -> PCA:
    """PCA of `num_samples` rows of width `dim` streamed as chunks, keeping the fewest
    components whose cumulative explained-variance ratio reaches `threshold`.

    Plain PCA by SVD, in float64; for more samples than dimensions the covariance is
    streamed, so memory stays O(dim^2) whatever the number of windows.
    """
    if not 0.0 < threshold <= 1.0:
        raise InputError(f"explained-variance threshold must be in (0, 1], got {threshold}")
    if num_samples <= dim:
        # Few windows: SVD of the centred data itself, O(W^2 D) instead of O(D^3).
        data = np.concatenate(list(tqdm(data_chunks(), desc=desc, unit="chunk", leave=False)), axis=0)
        mean = data.mean(axis=0)
        _, singular, vt = np.linalg.svd(data - mean, full_matrices=False)
        s = np.zeros(dim)
        s[: singular.shape[0]] = singular**2 / max(num_samples - 1, 1)
        u = np.zeros((dim, dim))
        u[:, : vt.shape[0]] = vt.T
    else:
        # Many windows: stream the covariance in float64, memory O(D^2) for any W; the SVD
        # of a symmetric PSD matrix gives its eigenvalues.
        total = np.zeros(dim)
        scatter = np.zeros((dim, dim))
        for chunk in tqdm(data_chunks(), desc=desc, unit="chunk", leave=False):
            total += chunk.sum(axis=0)
            scatter += chunk.T @ chunk
        mean = total / num_samples
        covariance = (scatter - num_samples * np.outer(mean, mean)) / max(num_samples - 1, 1)
        covariance = 0.5 * (covariance + covariance.T)
        u, s, _ = np.linalg.svd(covariance, hermitian=True)
    variance_sum = s.sum()
    ratio = s / variance_sum if variance_sum > 0 else np.zeros_like(s)
    cumulative = np.cumsum(ratio)
    # Smallest m with Q(m) >= threshold (tolerating round-off at threshold = 1).
    num_components = int(np.searchsorted(cumulative, threshold - 1e-12) + 1) if variance_sum > 0 else 1
    num_components = min(num_components, dim)
    return PCA(
        mean=mean, components=u[:, :num_components].T.copy(), explained_variance=s, explained_variance_ratio=ratio
    )


class LinearMotionModel(nn.Module):
    """Fixed (non-trainable) linear motion basis; decode/project are differentiable."""

    def __init__(
        self,
        rot: PCA,
        body: PCA,
        window_length: int,
        fps: float,
        body_fingerprint: str,
        threshold_rot: float,
        threshold_body: float,
        num_windows: int,
        whiten: bool = False,
        root_relative: bool = False,
    ):
        super().__init__()
        steps = window_length - 1
        if rot.components.shape[1] != ROT_DIM * steps or body.components.shape[1] != BODY_DIM * steps:
            raise InputError(
                f"PCA widths {rot.components.shape[1]}/{body.components.shape[1]} do not match a "
                f"{window_length}-frame window ({ROT_DIM * steps}/{BODY_DIM * steps})"
            )
        self.window_length = int(window_length)
        self.fps = float(fps)
        self.body_fingerprint = str(body_fingerprint)
        self.threshold_rot = float(threshold_rot)
        self.threshold_body = float(threshold_body)
        self.num_windows = int(num_windows)
        self.whiten = bool(whiten)
        self.root_relative = bool(root_relative)
        self.explained_variance_rot = np.asarray(rot.explained_variance, np.float64)
        self.explained_variance_body = np.asarray(body.explained_variance, np.float64)
        self.explained_variance_ratio_rot = np.asarray(rot.explained_variance_ratio, np.float64)
        self.explained_variance_ratio_body = np.asarray(body.explained_variance_ratio, np.float64)
        as_t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
        self.register_buffer("mean_rot", as_t(rot.mean))  # (3(T-1),)
        self.register_buffer("components_rot", as_t(rot.components))  # (K_rot, 3(T-1))
        self.register_buffer("mean_body", as_t(body.mean))  # (69(T-1),)
        self.register_buffer("components_body", as_t(body.components))  # (K_body, 69(T-1))
        # Per-coefficient scale: sqrt(eigenvalue) when whitened, else 1 (derived, not stored).
        for name, pca in (("rot", rot), ("body", body)):
            k = pca.components.shape[0]
            std = np.sqrt(np.maximum(np.asarray(pca.explained_variance[:k], np.float64), 1e-12))
            self.register_buffer(f"scale_{name}", as_t(std if self.whiten else np.ones(k)), persistent=False)

    # ------------------------------------------------------------------ sizes
    @property
    def num_rot(self) -> int:
        return int(self.components_rot.shape[0])

    @property
    def num_body(self) -> int:
        return int(self.components_body.shape[0])

    @property
    def code_dim(self) -> int:
        return self.num_rot + self.num_body

    # ------------------------------------------------------------------ fitting
    @classmethod
    def fit(
        cls,
        windows: np.ndarray,
        fps: float,
        body_fingerprint: str,
        threshold_rot: float = 0.9,
        threshold_body: float = 0.9,
        whiten: bool = False,
        root_relative: bool = False,
    ) -> "LinearMotionModel":
        """windows: (W, T, 72) axis-angle training pose windows (W >= 2)."""
        windows = np.asarray(windows)
        if windows.ndim != 3 or windows.shape[2] != POSE_DIM or windows.shape[1] < 2:
            raise InputError(f"pose windows must be (W, T >= 2, 72), got {windows.shape}")
        if windows.shape[0] < 2:
            raise InputError(f"the motion PCA needs at least 2 windows, got {windows.shape[0]}")
        if not np.isfinite(windows).all():
            raise InputError("pose windows contain NaN or infinite values")
        num_windows, length = windows.shape[:2]
        steps = length - 1

        def chunks(part: slice):
            def generate():
                for start in range(0, num_windows, _CHUNK):
                    w = torch.from_numpy(windows[start : start + _CHUNK].astype(np.float64))
                    deltas = pose_deltas(w, root_relative).numpy()  # (w, T-1, 72)
                    yield deltas[..., part].reshape(w.shape[0], -1)

            return generate

        rot = fit_pca(chunks(slice(0, ROT_DIM)), ROT_DIM * steps, num_windows, threshold_rot, "LMM PCA (orientation)")
        body = fit_pca(
            chunks(slice(ROT_DIM, POSE_DIM)), BODY_DIM * steps, num_windows, threshold_body, "LMM PCA (body)"
        )
        return cls(
            rot,
            body,
            length,
            fps,
            body_fingerprint,
            threshold_rot,
            threshold_body,
            num_windows,
            whiten=whiten,
            root_relative=root_relative,
        )

    # ------------------------------------------------------------------ decode / project
    def decode(self, c_p: torch.Tensor, c_m: torch.Tensor) -> torch.Tensor:
        """c_p (B, 72) initial pose, c_m (B, K) motion code -> poses (B, T, 72)."""
        if c_p.ndim != 2 or c_p.shape[1] != POSE_DIM:
            raise InputError(f"c_p must be (B, 72), got {tuple(c_p.shape)}")
        if c_m.ndim != 2 or c_m.shape != (c_p.shape[0], self.code_dim):
            raise InputError(f"c_m must be ({c_p.shape[0]}, {self.code_dim}), got {tuple(c_m.shape)}")
        batch, steps = c_p.shape[0], self.window_length - 1
        rot = (c_m[:, : self.num_rot] * self.scale_rot) @ self.components_rot + self.mean_rot  # (B, 3(T-1))
        body = (c_m[:, self.num_rot :] * self.scale_body) @ self.components_body + self.mean_body  # (B, 69(T-1))
        rot, body = rot.reshape(batch, steps, ROT_DIM), body.reshape(batch, steps, BODY_DIM)
        later_body = c_p[:, None, ROT_DIM:] + body
        if self.root_relative:
            r0 = axis_angle_to_matrix(c_p[:, :ROT_DIM])[:, None]  # (B, 1, 3, 3)
            later_root = matrix_to_axis_angle(r0 @ axis_angle_to_matrix(rot))
        else:
            later_root = c_p[:, None, :ROT_DIM] + rot
        return torch.cat([c_p[:, None], torch.cat([later_root, later_body], dim=-1)], dim=1)

    def project(self, poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """poses (B, T, 72) -> (c_p (B, 72), c_m (B, K)), the least-squares codes."""
        if poses.ndim != 3 or poses.shape[1:] != (self.window_length, POSE_DIM):
            raise InputError(f"poses must be (B, {self.window_length}, 72), got {tuple(poses.shape)}")
        batch = poses.shape[0]
        deltas = pose_deltas(poses, self.root_relative)
        rot = deltas[..., :ROT_DIM].reshape(batch, -1) - self.mean_rot
        body = deltas[..., ROT_DIM:].reshape(batch, -1) - self.mean_body
        c_m = torch.cat(
            [(rot @ self.components_rot.T) / self.scale_rot, (body @ self.components_body.T) / self.scale_body], dim=1
        )
        return poses[:, 0], c_m

    # ------------------------------------------------------------------ files
    def metadata(self) -> dict:
        return {
            "format": LMM_FORMAT,
            "window_length": self.window_length,
            "fps": self.fps,
            "body_fingerprint": self.body_fingerprint,
            "threshold_rot": self.threshold_rot,
            "threshold_body": self.threshold_body,
            "num_windows": self.num_windows,
            "num_rot": self.num_rot,
            "num_body": self.num_body,
            "whiten": self.whiten,
            "root_relative": self.root_relative,
        }

    def save(self, path: str | Path) -> None:
        save_npz_atomic(
            path,
            metadata=np.array(json.dumps(self.metadata())),
            mean_rot=self.mean_rot.double().cpu().numpy(),
            components_rot=self.components_rot.double().cpu().numpy(),
            explained_variance_rot=self.explained_variance_rot,
            explained_variance_ratio_rot=self.explained_variance_ratio_rot,
            mean_body=self.mean_body.double().cpu().numpy(),
            components_body=self.components_body.double().cpu().numpy(),
            explained_variance_body=self.explained_variance_body,
            explained_variance_ratio_body=self.explained_variance_ratio_body,
        )

    @classmethod
    def from_parts(cls, rot: PCA, body: PCA, meta: dict, path: str | Path | None = None) -> "LinearMotionModel":
        """The model from its two PCAs and `metadata()` (a file or a checkpoint's copy)."""
        if meta.get("format") not in (1, LMM_FORMAT):
            raise InputError(f"unsupported linear motion model format {meta.get('format')}", path)
        return cls(
            rot,
            body,
            int(meta["window_length"]),
            float(meta["fps"]),
            str(meta["body_fingerprint"]),
            float(meta["threshold_rot"]),
            float(meta["threshold_body"]),
            int(meta["num_windows"]),
            whiten=bool(meta.get("whiten", False)),
            root_relative=bool(meta.get("root_relative", False)),
        )

    @classmethod
    def load(cls, path: str | Path, body_fingerprint: str | None = None) -> "LinearMotionModel":
        """Load a saved model; with `body_fingerprint`, refuse one fitted for another body."""
        path = Path(path)
        arrays = load_npz(path, "linear motion model")
        try:
            meta = json.loads(str(arrays["metadata"]))
            parts = {}
            for name in ("rot", "body"):
                parts[name] = PCA(
                    mean=arrays[f"mean_{name}"],
                    components=arrays[f"components_{name}"],
                    explained_variance=arrays[f"explained_variance_{name}"],
                    explained_variance_ratio=arrays[f"explained_variance_ratio_{name}"],
                )
                _check_pca(parts[name], path, name)
            model = cls.from_parts(parts["rot"], parts["body"], meta, path)
        except KeyError as exc:
            raise InputError(f"linear motion model is missing key {exc}", path) from None
        except (json.JSONDecodeError, TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"malformed linear motion model metadata ({exc})", path) from None
        if body_fingerprint is not None and model.body_fingerprint != body_fingerprint:
            raise InputError(
                f"fitted for body {model.body_fingerprint}, but the body model is {body_fingerprint}", path
            )
        return model


def pose_deltas(poses: torch.Tensor, root_relative: bool) -> torch.Tensor:
    """(B, T, 72) poses -> (B, T-1, 72) LMM deltas from frame 0: axis-angle differences, the
    root's as log(R_0^T R_t) when `root_relative` (the module docstring). Fit and project
    both go through this."""
    deltas = poses[:, 1:] - poses[:, :1]
    if not root_relative:
        return deltas
    r0 = axis_angle_to_matrix(poses[:, :1, :ROT_DIM])
    root = matrix_to_axis_angle(r0.transpose(-1, -2) @ axis_angle_to_matrix(poses[:, 1:, :ROT_DIM]))
    return torch.cat([root, deltas[..., ROT_DIM:]], dim=-1)


def _check_pca(pca: PCA, path: Path, name: str) -> None:
    if pca.components.ndim != 2 or pca.mean.shape != (pca.components.shape[1],):
        raise InputError(f"{name} PCA: components {pca.components.shape} and mean {pca.mean.shape} disagree", path)
    if (
        pca.explained_variance.shape != (pca.components.shape[1],)
        or pca.explained_variance_ratio.shape != pca.explained_variance.shape
    ):
        raise InputError(f"{name} PCA: explained-variance arrays have the wrong length", path)
    for key, a in (("mean", pca.mean), ("components", pca.components), ("explained variance", pca.explained_variance)):
        if not np.isfinite(a).all():
            raise InputError(f"{name} PCA: {key} contains NaN or infinite values", path)
