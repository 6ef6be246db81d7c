"""H4D: compositional encoder + (LMM, Motion-Comp, Shape-Comp, body model) decoder.

    model = H4D(config, body, lmm)
    codes = model.encode(points)              # points (B, T, N, 3), translation removed
    out = model.decode(codes, stage=2)        # poses, offsets, naked / clothed vertices, ...

`decode` never touches the encoder, so applications may optimise `Codes` directly
(auto-decoding) after `drop_encoder()`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import torch
from torch import nn

from h4d.body.joints import SMPL_PARENTS
from h4d.body.rotations import axis_angle_to_matrix, canonical_window, matrix_to_axis_angle, yaw_matrices
from h4d.data.correspondences import pose_part_ids
from h4d.errors import InputError
from h4d.geometry.mesh_hierarchy import MeshHierarchy, build_mesh_hierarchy
from h4d.model.config import H4DConfig
from h4d.data.landmarks import surface_landmark_ids
from h4d.model.encoders import CompositionalEncoder, Encoded
from h4d.model.landmark_fit import LandmarkFit, fit_landmarks, fit_motion_codes
from h4d.model.lmm import LinearMotionModel
from h4d.model.motion_comp import MotionComp
from h4d.model.shape_comp import ShapeComp


@dataclass
class Codes:
    c_s: torch.Tensor  # (B, 10) shape (SMPL betas)
    c_p: torch.Tensor  # (B, 72) pose of frame 0
    c_m: torch.Tensor  # (B, K) motion code (LMM coefficients)
    c_a: torch.Tensor  # (B, 128) auxiliary code

    def detach(self) -> "Codes":
        return Codes(*(getattr(self, f.name).detach() for f in fields(self)))

    def to(self, *args, **kwargs) -> "Codes":
        return Codes(*(getattr(self, f.name).to(*args, **kwargs) for f in fields(self)))

    def tensors(self) -> list[torch.Tensor]:
        return [getattr(self, f.name) for f in fields(self)]


@dataclass
class Decoded:
    poses_lmm: torch.Tensor  # (B, T, 72) linear-motion-model poses
    poses: torch.Tensor  # (B, T, 72) final poses (LMM + Motion-Comp residual in stage 2)
    offsets: torch.Tensor | None  # (B, T, V, 3) canonical clothing offsets (stage 2)
    vertices_naked: torch.Tensor  # (B, T, V, 3) body with the final poses, no clothing
    vertices_clothed: torch.Tensor | None  # (B, T, V, 3) offsets added before skinning
    vertices_lmm: torch.Tensor | None  # (B, T, V, 3) body with the LMM poses (stage 1: = naked)
    joints: torch.Tensor  # (B, T, 24, 3)
    keypoints: torch.Tensor  # (B, T, 45, 3)
    offset_frames: torch.Tensor | None = None  # (F,) frames of `offsets` when decoded for a subset


@dataclass
class LandmarkEncoding:
    """What the landmark path of the encoder found for a batch of windows: the fitted shape and
    rotations, and c_p, c_m (the same for any per-frame translation of the points), and the
    voted landmarks (which move with it: the fit's landmark term compares each frame's set
    about its own mean, so the centring of the call that voted them serves every later one)."""

    fitted: tuple[torch.Tensor, torch.Tensor]  # betas (B, 10), rotations (B, T, J, 3, 3)
    c_p: torch.Tensor  # (B, 72)
    c_m: torch.Tensor  # (B, K)
    marks: torch.Tensor | None = None  # (B, T, L, 3) the voted landmarks, in the voting call's centring
    weights: torch.Tensor | None = None  # (B, T, L) their weights in the body fit


class H4D(nn.Module):
    def __init__(
        self,
        config: H4DConfig,
        body: nn.Module,
        lmm: LinearMotionModel | None,
        hierarchy: MeshHierarchy | None = None,
        hierarchy_cache: str | Path | None = None,
    ):
        super().__init__()
        self.config = config
        if config.use_lmm:
            if lmm is None:
                raise InputError("H4D with use_lmm=True needs a LinearMotionModel")
            if lmm.window_length != config.num_frames:
                raise InputError(f"LMM window of {lmm.window_length} frames, config wants {config.num_frames}")
            if lmm.body_fingerprint != body.fingerprint:
                raise InputError(f"LMM fitted for body {lmm.body_fingerprint}, body model is {body.fingerprint}")
        self.lmm = lmm if config.use_lmm else None
        self.motion_dim = lmm.code_dim if config.use_lmm else config.motion_dim_without_lmm
        self.body = body
        # a 72-d pose is SMPL's 24 joints on any body (BodyModel.full_pose maps it onto larger skeletons)
        part_template = None
        if config.encoder.part_head and config.encoder.part_assignment == "canonical":
            parts = pose_part_ids(body.segmentation, body.parents, body.keypoint_joint_ids)
            part_template = (body.v_template, parts)
        self.encoder: CompositionalEncoder | None = CompositionalEncoder(
            config, self.motion_dim, SMPL_PARENTS if config.pose_dim == 72 else None, part_template
        )
        if config.encoder.landmarks:  # the body's surface landmarks, placed by rule (h4d.data.landmarks)
            self.register_buffer("landmark_vertex_ids", surface_landmark_ids(body), persistent=False)
        mc = config.motion_comp
        self.motion_comp = (
            MotionComp(self.motion_dim, config.aux_dim, config.pose_dim, mc.gru_hidden, mc.gru_layers)
            if config.use_motion_comp
            else None
        )
        self.shape_comp = None
        # Kept so checkpoints can store the exact hierarchy (MeshHierarchy.save): a rebuild
        # with another decimation library version could change the level sizes.
        self.hierarchy: MeshHierarchy | None = None
        if config.use_shape_comp:
            if hierarchy is None:
                hierarchy = build_mesh_hierarchy(
                    body.v_template.detach().cpu().double().numpy(),
                    body.faces.cpu().numpy(),
                    config.shape_comp.num_levels,
                    hierarchy_cache,
                )
            if hierarchy.level_sizes[0] != body.num_vertices:
                raise InputError(
                    f"mesh hierarchy has {hierarchy.level_sizes[0]} vertices, body has {body.num_vertices}"
                )
            self.hierarchy = hierarchy
            self.shape_comp = ShapeComp(hierarchy, config.shape_comp, config.aux_dim, config.shape_comp_gru)

    # ------------------------------------------------------------------ encoder
    def encode(
        self, points: torch.Tensor, landmarks: "LandmarkEncoding | None" = None, one_sided: bool = False
    ) -> Codes:
        """points (B, T, N, 3), global translation removed -> Codes. `one_sided`: the points
        are what depth cameras see of the person (one side), read by the estimator for such
        input where the model has one (encoder.view_landmarks)."""
        return self._encode(points, landmarks, one_sided)[0]

    def encode_with_frames(self, points: torch.Tensor) -> tuple[Codes, Encoded]:
        """`encode`, plus what the encoder read on the way, training signals: the per-frame
        rotations (B, T, J, 3, 3) of its per-frame pose head (config.encoder.frame_pose_head,
        else None) and the per-point part / canonical estimates (encoder.part_head, else None)."""
        codes, encoded, _ = self._encode(points, None, False)
        return codes, encoded

    def encode_with_landmarks(
        self, points: torch.Tensor, landmarks: "LandmarkEncoding | None" = None, one_sided: bool = False
    ) -> tuple[Codes, "LandmarkEncoding | None"]:
        """`encode`, and with encoder.landmarks what its landmark path found (else None).

        That path (the votes, the body fit, the code fit) is exactly equivariant to a
        translation of each frame: its answer for the same points centred another way is the
        same shape, rotations and codes. `landmarks` = that answer from an earlier call on the
        same points (e.g. before a better translation estimate) skips it; only the networks that
        read the centred points (c_a, ...) run again. `one_sided` as in `encode`."""
        codes, _, found = self._encode(points, landmarks, one_sided)
        return codes, found

    def _encode(
        self, points: torch.Tensor, landmarks: "LandmarkEncoding | None", one_sided: bool
    ) -> tuple[Codes, Encoded, "LandmarkEncoding | None"]:
        if self.encoder is None:
            raise InputError("this H4D model has no encoder (dropped for auto-decoding)")
        lm = self.config.encoder.landmarks
        if landmarks is not None and not lm:
            raise InputError("landmarks were given to a model without encoder.landmarks")
        fitted, marks, weights = None, None, None
        if lm and landmarks is None:
            fits, marks, weights = self.fit_frames(points, one_sided)
            betas = torch.stack([f.betas for f in fits])
            poses = torch.stack([f.poses for f in fits]).reshape(*points.shape[:2], -1, 3)
            fitted = (betas, axis_angle_to_matrix(poses))
        elif lm:
            fitted, marks, weights = landmarks.fitted, landmarks.marks, landmarks.weights
        encoded = self.encoder(points, fitted)
        codes = Codes(encoded.c_s, encoded.c_p, encoded.c_m, encoded.c_a)
        rotations = encoded.frame_rotations
        if lm and not self.config.encoder.landmark_motion_residual:
            codes.c_m = torch.zeros_like(codes.c_m)  # c_m = the LMM projection alone (below)
        if self.config.encoder.motion_from_frames:
            smoothed = smooth_rotations(rotations, self.config.encoder.frame_smoothing)
            frame_poses = matrix_to_axis_angle(smoothed).reshape(*rotations.shape[:2], -1)
            codes.c_m = codes.c_m + self.lmm.project(canonical_window(frame_poses))[1]
            if lm and self.config.encoder.landmark_code_steps and landmarks is not None:
                codes.c_p, codes.c_m = landmarks.c_p, landmarks.c_m
            elif lm and self.config.encoder.landmark_code_steps:
                fitted_codes = [
                    fit_motion_codes(
                        self.body,
                        self.lmm,
                        fits[b].betas,
                        fits[b].transl,
                        marks[b],
                        self.landmark_vertex_ids,
                        weights[b],
                        codes.c_p[b],
                        codes.c_m[b],
                        steps=self.config.encoder.landmark_code_steps,
                        lr=self.config.encoder.landmark_code_lr,
                    )
                    for b in range(points.shape[0])
                ]
                codes.c_p = torch.stack([c for c, _ in fitted_codes])
                codes.c_m = torch.stack([c for _, c in fitted_codes])
        if not all(torch.isfinite(t).all() for t in codes.tensors()):
            raise InputError("the encoder produced non-finite codes (are the network weights damaged?)")
        found = LandmarkEncoding(fitted, codes.c_p, codes.c_m, marks, weights) if lm else None
        return codes, encoded, found

    @torch.no_grad()
    def fit_frames(
        self, points: torch.Tensor, one_sided: bool = False, nets: tuple | None = None
    ) -> tuple[list[LandmarkFit], torch.Tensor, torch.Tensor]:
        """encoder.landmarks: every frame's landmarks voted by the landmark network (over
        encoder.landmark_turns turns of the frame, combined by encoder.landmark_turn_fusion),
        then the body fitted to each window's (weights 1 / (spread^2 + 1 cm^2): votes the
        points agree on count more). points (B, T, N, 3) -> one LandmarkFit per window, the
        landmarks (B, T, L, 3) and their weights (B, T, L). `one_sided`: read by
        encoder.view_landmark_net (trained on one-camera views) where the model has one.
        `nets`: estimators whose turns are pooled into one fusion instead (a probe's choice)."""
        if self.encoder is None or self.encoder.landmark_net is None:
            raise InputError("this H4D model has no landmark estimator (encoder.landmarks)")
        if nets is None:
            view = self.encoder.view_landmark_net
            nets = (view if one_sided and view is not None else self.encoder.landmark_net,)
        batch, frames = points.shape[:2]
        enc = self.config.encoder
        flat = points.reshape(batch * frames, *points.shape[2:])
        turned, variances = [], []
        for net in nets:
            for turn in range(enc.landmark_turns):  # test-time turns about the vertical
                rotation = yaw_matrices(flat.new_full((1,), 2 * torch.pi * turn / enc.landmark_turns))[0]
                votes = net(flat @ rotation.T)
                turned.append(votes.landmarks @ rotation)
                variances.append(votes.spread.square())
        answers, spread2 = torch.stack(turned), torch.stack(variances)  # (K, M, L, 3), (K, M, L)
        share = 1.0 / (spread2 + 1e-4) if enc.landmark_turn_fusion == "precision" else torch.ones_like(spread2)
        share = share / share.sum(0, keepdim=True)
        marks = (share[..., None] * answers).sum(0).reshape(batch, frames, -1, 3)
        variance = spread2.mean(0)  # the fit's weights below: as with one turn, from the votes' spread
        weights = (1.0 / (variance + 1e-4)).reshape(batch, frames, -1)
        fits = [
            fit_landmarks(
                self.body,
                marks[b],
                self.landmark_vertex_ids,
                weights[b],
                lm_steps=enc.landmark_fit_steps,
                shape_prior=enc.landmark_shape_prior,
            )
            for b in range(batch)
        ]
        return fits, marks, weights

    def drop_encoder(self) -> None:
        self.encoder = None

    # ------------------------------------------------------------------ decoder
    def decode(
        self,
        codes: Codes,
        stage: int = 2,
        with_clothed: bool = True,
        with_lmm_body: bool = False,
        offset_frames: torch.Tensor | None = None,
        vertex_ids: torch.Tensor | None = None,
        shape_aux: torch.Tensor | None = None,
    ) -> Decoded:
        """Codes -> Decoded. Stage 1 is the LMM body only; stage 2 adds Motion-Comp and Shape-Comp.

        `shape_aux` (B, aux) is the auxiliary code Shape-Comp reads (default codes.c_a):
        motion retargeting gives the identity's c_a to Shape-Comp and the motion's to Motion-Comp.
        `with_lmm_body` also skins the LMM poses in stage 2 (for the loss's lambda_r1 term).
        For training's cheaper estimates: `offset_frames` (F,) runs Shape-Comp's graph decoder
        on those frames only (its GRU still sees all; offsets are then (B, F, V, 3) and no
        clothed body is skinned), and `vertex_ids` (K,) skins only those body vertices."""
        if stage not in (1, 2):
            raise InputError(f"stage must be 1 or 2, got {stage}")
        self._check_codes(codes)
        frames = self.config.num_frames
        if self.lmm is not None:
            poses_lmm = self.lmm.decode(codes.c_p, codes.c_m)
        else:  # "-LMM": no linear motion, every frame starts from the initial pose
            poses_lmm = codes.c_p[:, None].expand(-1, frames, -1)
        poses, offsets = poses_lmm, None
        if stage == 2:
            if self.motion_comp is not None:
                poses = poses_lmm + self.motion_comp(codes.c_m, codes.c_a, poses_lmm)
            if self.shape_comp is not None:
                if shape_aux is not None and tuple(shape_aux.shape) != tuple(codes.c_a.shape):
                    raise InputError(f"shape_aux must be {tuple(codes.c_a.shape)}, got {tuple(shape_aux.shape)}")
                offsets = self.shape_comp(codes.c_a if shape_aux is None else shape_aux, poses, offset_frames)
        else:
            offset_frames = None
        with_clothed = with_clothed and offsets is not None and offset_frames is None
        # one skinning pass gives the naked and the clothed body (same poses, same transforms)
        both = self.body.forward_sequence(codes.c_s, poses, offsets if with_clothed else None, vertex_ids)
        naked = _Skinned(vertices=both.vertices, joints=both.joints[:, :, :24], keypoints=both.keypoints)
        clothed = both.vertices_clothed
        if stage == 1:
            vertices_lmm = naked.vertices
        else:
            vertices_lmm = self._skin(codes.c_s, poses_lmm, None, vertex_ids).vertices if with_lmm_body else None
        return Decoded(
            poses_lmm=poses_lmm,
            poses=poses,
            offsets=offsets,
            vertices_naked=naked.vertices,
            vertices_clothed=clothed,
            vertices_lmm=vertices_lmm,
            joints=naked.joints,
            keypoints=naked.keypoints,
            offset_frames=offset_frames if offsets is not None else None,
        )

    def forward(self, points: torch.Tensor, stage: int = 2) -> tuple[Codes, Decoded]:
        codes = self.encode(points)
        return codes, self.decode(codes, stage)

    # ------------------------------------------------------------------ helpers
    def _skin(
        self,
        betas: torch.Tensor,
        poses: torch.Tensor,
        offsets: torch.Tensor | None,
        vertex_ids: torch.Tensor | None = None,
    ):
        """Run the body on every frame; returns tensors shaped (B, T, ...). With offsets the
        vertices are the clothed ones (keypoints always from the naked body); `vertex_ids`
        skins only those vertices."""
        out = self.body.forward_sequence(betas, poses, offsets, vertex_ids)
        return _Skinned(
            vertices=out.vertices if offsets is None else out.vertices_clothed,
            joints=out.joints[:, :, :24],
            keypoints=out.keypoints,
        )

    def _check_codes(self, codes: Codes) -> None:
        if codes.c_p.ndim != 2:
            raise InputError(f"c_p must be (B, {self.config.pose_dim}), got {tuple(codes.c_p.shape)}")
        batch = codes.c_p.shape[0]
        expected = {
            "c_s": (batch, self.config.shape_dim),
            "c_p": (batch, self.config.pose_dim),
            "c_m": (batch, self.motion_dim),
            "c_a": (batch, self.config.aux_dim),
        }
        for name, shape in expected.items():
            value = getattr(codes, name)
            if tuple(value.shape) != shape:
                raise InputError(f"{name} must be {shape}, got {tuple(value.shape)}")
            if not torch.isfinite(value).all():
                raise InputError(f"{name} contains NaN or infinite values")


def smooth_rotations(rotations: torch.Tensor, sigma: float) -> torch.Tensor:
    """(B, T, J, 3, 3) rotations -> the same, each joint's matrices averaged over time with a
    Gaussian of `sigma` frames (edges reflected) and projected back onto SO(3) (SVD).
    sigma <= 0 returns the input."""
    if sigma <= 0:
        return rotations
    frames = rotations.shape[1]
    radius = min(int(3 * sigma + 0.5), frames - 1)
    offsets = torch.arange(-radius, radius + 1, device=rotations.device)
    kernel = torch.exp(-0.5 * (offsets / sigma) ** 2).to(rotations.dtype)
    kernel = kernel / kernel.sum()
    index = (torch.arange(frames, device=rotations.device)[:, None] + offsets[None]).abs()
    index = torch.where(index >= frames, 2 * (frames - 1) - index, index)  # reflect at both ends
    mean = (rotations[:, index] * kernel[None, None, :, None, None, None]).sum(2)  # (B, T, J, 3, 3)
    u, _, vh = torch.linalg.svd(mean)
    fix = torch.ones_like(mean[..., 0])
    fix[..., -1] = torch.sign(torch.linalg.det(u @ vh))
    return u @ torch.diag_embed(fix) @ vh


@dataclass
class _Skinned:
    vertices: torch.Tensor
    joints: torch.Tensor
    keypoints: torch.Tensor
