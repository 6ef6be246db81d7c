"""Network widths, ablation switches and loss weights of H4D. Defaults = REFERENCE.md."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from h4d.errors import InputError


@dataclass
class EncoderConfig:
    spatial_hidden: int = 128  # h of the ResNet-PointNet (fc_pos 3 -> 2h, blocks 2h -> h)
    spatial_blocks: int = 5
    frame_hidden: int = 128  # h of the shallow per-frame PointNet
    frame_layers: int = 3
    frame_feature: int = 128  # per-frame feature fed to the temporal GRUs
    # Width of the per-frame PointNet's last per-point layer, i.e. of the max-pooled
    # descriptor of a frame (0 = frame_hidden, the paper's shallow PointNet).
    frame_pool_width: int = 0
    # Beyond the paper: local geometry in the per-frame PointNet, from each point's this many
    # nearest neighbours (ShallowPointNet.local_patch; 0 = off, the paper's PointNet).
    frame_local_k: int = 0
    gru_hidden: int = 512
    gru_layers: int = 2
    # Output of the initial-pose encoder: "axis_angle" (the paper: 72 numbers regressed
    # directly) or "rot6d" (24 continuous 6D rotations, turned into c_p's axis-angle).
    pose_head: str = "axis_angle"
    # Beyond the paper: a per-frame pose read-out (24 6D rotations per frame) on the shared
    # per-frame PointNet feature, supervised with every frame's rotations, and fed to the
    # motion GRU beside the feature. The GRU then maps per-frame poses to the LMM code (a
    # near-linear map) instead of learning pose perception from c_m's loss alone.
    frame_pose_head: bool = False
    # With frame_pose_head and the LMM: c_m = lmm.project(per-frame poses) + the motion GRU's
    # output (a residual that starts near 0). The code is then exactly as good as the
    # per-frame poses from the first step on, instead of a GRU regressing it from scratch
    # (which collapsed to a constant on CPU budgets: docs/notes/results-h4d-cpu-v1.md).
    motion_from_frames: bool = False
    # Gaussian smoothing (sigma in frames; 0 = none) of the per-frame rotations before the LMM
    # projection: the per-frame root is noisy frame to frame and the projection passes that
    # noise into the high orientation components (docs/notes/results-h4d-cpu-v1.md "Jitter").
    frame_smoothing: float = 0.0
    # Beyond the paper (PTF-style per-point supervision): a per-point head on the per-frame
    # PointNet predicts each point's body part and its position on the canonical body; the
    # per-frame rotations are then a part-wise Kabsch fit of those (h4d.model.part_rotations)
    # refined by a learned residual rotation (starting at the identity). Needs frame_pose_head.
    part_head: bool = False
    part_head_hidden: int = 64  # hidden width of the per-point head
    part_head_layers: int = 1  # its hidden layers
    # Give every point its frame's max-pooled descriptor too (PointNet's segmentation design):
    # the last per-point layer alone has seen the frame only through the earlier pool-concats.
    part_head_global: bool = False
    # Which part a point counts for in the fit: "classifier" (the head's 24-way argmax) or
    # "canonical" (the part of the template where its predicted position lands,
    # h4d.model.part_lookup: the positions learn much faster than the classes).
    part_assignment: str = "classifier"
    # c_p = the per-frame rotations of frame 0 (no separate initial-pose PointNet).
    pose_from_frames: bool = False
    # Beyond the paper: a dense per-frame landmark estimator (h4d.model.landmark_net: every
    # point votes for the 24 joints and 69 surface landmarks) and a fit of the body to those
    # landmarks (h4d.fit.landmark_fit) give every frame's rotations (twist included) and the
    # window's shape: c_s = the fitted shape, c_p = frame 0's fitted pose, and the per-frame
    # rotations replace the per-frame pose head's in c_m = lmm.project(...) + the motion GRU.
    landmarks: bool = False
    landmark_point_widths: tuple[int, ...] = (64, 128)
    landmark_global_width: int = 256
    landmark_head_widths: tuple[int, ...] = (256, 128)
    landmark_fit_steps: int = 8  # Levenberg-Marquardt steps of the fit
    landmark_shape_prior: float = 1e-6  # weight of |beta|^2 against the mean squared landmark distance (m^2)
    # c_m = lmm.project(fitted poses) alone: the motion GRU's residual is left out (a GRU
    # trained on another per-frame head, or an LMM it was not trained with, adds noise).
    landmark_motion_residual: bool = True
    # Adam steps fitting (c_p, c_m) through the LMM to the landmarks, from the projection of
    # the per-frame fit (h4d.model.landmark_fit.fit_motion_codes); 0 = the projection alone.
    landmark_code_steps: int = 0
    landmark_code_lr: float = 0.05
    # Test-time turns: the estimator also reads the frame turned by k/K of a full turn about
    # the vertical (k = 1..K-1) and the K answers, turned back, are combined (1 = none):
    # "precision" weighs each turn's landmark by 1 / its vote spread^2 (a turn whose points
    # disagree about a landmark counts less; 2 mm better than "mean" on 10 `test` windows
    # at 4 turns, docs/notes/results-h4d-0.5.0.md), "mean" averages them.
    landmark_turns: int = 1
    landmark_turn_fusion: str = "precision"
    # A second estimator for one-sided input (what one or a few depth cameras see: depth
    # recordings, spatial completion; `reconstruct(partial=True)` or with `viewpoints`), trained
    # with `landmarks train --view`: one-camera views cost an estimator trained on them 2-8 % on
    # whole clouds and gain it 20-40 % on one side (docs/notes/results-h4d-0.5.0.md), so each input kind gets its own.
    view_landmarks: bool = False
    view_landmark_point_widths: tuple[int, ...] = (64, 128)
    view_landmark_global_width: int = 256
    view_landmark_head_widths: tuple[int, ...] = (256, 128)


@dataclass
class MotionCompConfig:
    gru_hidden: int = 512
    gru_layers: int = 2


@dataclass
class ShapeCompConfig:
    gru_hidden: int = 512
    gru_layers: int = 2
    latent_dim: int = 128  # per-frame clothing latent fed to the graph decoder
    pose_embed_hidden: int = 63
    pose_embed_dim: int = 32
    coarse_channels: int = 64  # channels of the fc output on the coarsest level
    block_widths: tuple[int, ...] = (512, 512, 256, 256, 128, 128, 64, 64)
    cheb_orders: tuple[int, int, int] = (1, 2, 1)  # Chebyshev terms of the three convs per block
    output_order: int = 2  # Chebyshev terms of the final conv to 3 channels
    num_levels: int = 4  # mesh levels V, V/2, V/4, V/8
    norm_groups: int = 32


@dataclass
class LossWeights:
    """Weights of the paper's Eq. (4) per training stage (supplementary Sec. 1.3), and of
    the direct terms beyond the paper (0 in the `paper` config)."""

    shape: float = 1.0  # lambda_s: ||c_s - beta*||^2
    lmm_vertices: float = 1.0  # lambda_r1 (stage 1): L1 of the LMM body
    motion_vertices: float = 0.0  # lambda_r2 (stage 2): L1 of the Motion-Comp body
    offsets: float = 0.0  # lambda_r3 (stage 2): L1 of the canonical offsets
    # Beyond the paper: direct supervision of what vertex L1 reaches only through skinning.
    rotations: float = 0.0  # mean ||R - R*||_F^2 over the stage's poses (every joint, every frame)
    root_rotation: float = 0.0  # the same for the root alone (the heading), every frame
    motion_code: float = 0.0  # mean (c_m - lmm.project(GT))^2 (unit scale with a whitened LMM)
    rest_vertices: float = 0.0  # L1 of the rest-pose shaped body: shape error as the surface sees it
    frame_rotations: float = 0.0  # mean ||R - R*||_F^2 of the encoder's per-frame pose head (frame_pose_head)
    point_parts: float = 0.0  # cross-entropy of the per-point body-part head (encoder.part_head)
    point_canonical: float = 0.0  # mean distance (m) of its canonical positions to the template's

    @classmethod
    def stage(cls, stage: int) -> "LossWeights":
        if stage == 1:
            return cls(shape=1.0, lmm_vertices=1.0, motion_vertices=0.0, offsets=0.0)
        if stage == 2:
            return cls(shape=1.0, lmm_vertices=0.0, motion_vertices=1.0, offsets=30.0)
        raise InputError(f"training stage must be 1 or 2, got {stage}")


@dataclass
class H4DConfig:
    num_frames: int = 30
    shape_dim: int = 10
    pose_dim: int = 72
    aux_dim: int = 128
    motion_dim_without_lmm: int = 90  # c_m size when the LMM is ablated away
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    motion_comp: MotionCompConfig = field(default_factory=MotionCompConfig)
    shape_comp: ShapeCompConfig = field(default_factory=ShapeCompConfig)
    stage1_loss: LossWeights = field(default_factory=lambda: LossWeights.stage(1))
    stage2_loss: LossWeights = field(default_factory=lambda: LossWeights.stage(2))
    # Ablations (paper Fig. 6a; PROTOCOL.md baselines).
    use_lmm: bool = True  # False = "-LMM": every frame starts from c_p, Motion-Comp does the rest
    use_motion_comp: bool = True  # False = "-Motion c_a": final poses are the LMM poses
    temporal_encoder: str = "gru"  # "pointnet" = "-GRU Enc.": OFlow-style PointNet over (x,y,z)*T
    use_shape_comp: bool = True  # False = "-Shape c_a": no clothing offsets
    shape_comp_gru: bool = True  # False = per-frame CAPE-style decoder (noise-robustness baseline)

    def __post_init__(self) -> None:
        if self.encoder.pose_head not in ("axis_angle", "rot6d"):
            raise InputError(f"encoder.pose_head must be 'axis_angle' or 'rot6d', got {self.encoder.pose_head!r}")
        if self.encoder.motion_from_frames and not (self.encoder.frame_pose_head and self.use_lmm):
            raise InputError("encoder.motion_from_frames needs encoder.frame_pose_head and use_lmm")
        if self.encoder.landmarks and not (self.encoder.frame_pose_head and self.temporal_encoder == "gru"):
            raise InputError("encoder.landmarks needs encoder.frame_pose_head and the GRU temporal encoder")
        if self.encoder.landmarks and self.encoder.part_head:
            raise InputError(
                "encoder.landmarks and encoder.part_head are two ways to the per-frame rotations: pick one"
            )
        if (
            self.encoder.landmark_fit_steps < 0
            or self.encoder.landmark_shape_prior < 0
            or self.encoder.landmark_code_steps < 0
        ):
            raise InputError("encoder.landmark_fit_steps, landmark_shape_prior and landmark_code_steps must be >= 0")
        if self.encoder.landmark_turns < 1 or not self.encoder.landmark_code_lr > 0:
            raise InputError("encoder.landmark_turns must be >= 1 and encoder.landmark_code_lr > 0")
        if self.encoder.view_landmarks and not self.encoder.landmarks:
            raise InputError("encoder.view_landmarks is a second landmark estimator: it needs encoder.landmarks")
        if self.encoder.landmark_turn_fusion not in ("mean", "precision"):
            raise InputError(
                f"encoder.landmark_turn_fusion must be 'mean' or 'precision', got {self.encoder.landmark_turn_fusion!r}"
            )
        if self.encoder.landmark_code_steps and not (self.use_lmm and self.encoder.motion_from_frames):
            raise InputError("encoder.landmark_code_steps fits the LMM codes: it needs use_lmm and motion_from_frames")
        if (self.encoder.part_head or self.encoder.pose_from_frames) and not self.encoder.frame_pose_head:
            raise InputError("encoder.part_head and encoder.pose_from_frames need encoder.frame_pose_head")
        if self.encoder.part_assignment not in ("classifier", "canonical"):
            raise InputError(
                f"encoder.part_assignment must be 'classifier' or 'canonical', got {self.encoder.part_assignment!r}"
            )
        if (self.encoder.part_head or self.encoder.pose_from_frames) and self.temporal_encoder != "gru":
            raise InputError("encoder.part_head and encoder.pose_from_frames need the GRU temporal encoder")
        if self.temporal_encoder not in ("gru", "pointnet"):
            raise InputError(f"temporal_encoder must be 'gru' or 'pointnet', got {self.temporal_encoder!r}")
        if len(self.shape_comp.block_widths) < self.shape_comp.num_levels:
            raise InputError("the offset decoder needs at least one block per mesh level")
        if self.num_frames < 2:
            raise InputError(f"num_frames must be >= 2, got {self.num_frames}")

    @classmethod
    def narrow(cls, **overrides: Any) -> "H4DConfig":
        """A CPU-sized variant: same structure, about a quarter of the widths."""
        config = cls(
            encoder=EncoderConfig(spatial_hidden=32, frame_hidden=32, frame_feature=64, gru_hidden=128),
            motion_comp=MotionCompConfig(gru_hidden=128),
            shape_comp=ShapeCompConfig(
                gru_hidden=128,
                latent_dim=64,
                coarse_channels=32,
                block_widths=(128, 128, 64, 64, 32, 32, 32, 32),
                norm_groups=8,
            ),
        )
        for key, value in overrides.items():
            setattr(config, key, value)
        config.__post_init__()
        return config
