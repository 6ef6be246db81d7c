"""H4D's compositional encoder: point-cloud sequences (B, T, N, 3) -> (c_s, c_p, c_m, c_a).

Shape and initial pose come from frame 0 through ResNet-PointNets; motion and auxiliary
codes from a shared per-frame shallow PointNet followed by one GRU each, read at the last
step. No correspondences between frames are needed, and N may be any number of points.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import nn

from h4d.body.rotations import matrix_to_axis_angle, rotation_6d_to_matrix
from h4d.errors import InputError
from h4d.model.config import EncoderConfig, H4DConfig
from h4d.data.landmarks import NUM_LANDMARKS
from h4d.model.gru_head import GRUHead
from h4d.model.landmark_net import LandmarkNet, LandmarkNetConfig
from h4d.model.part_lookup import TemplatePartGrid
from h4d.model.part_rotations import part_rotations
from h4d.model.pointnet import ResnetPointNet, ShallowPointNet
from h4d.model.widen import Segments


MAX_COORDINATE_M = 100.0  # no body point is this far from its root once translation is removed


def rest_pose_readout(layer: nn.Linear) -> nn.Linear:
    """Make a Linear that outputs 6D rotations start at the rest pose: identity 6D bias and
    small weights, so a fresh network predicts a T-pose rather than random twists."""
    with torch.no_grad():
        layer.weight.mul_(0.1)
        layer.bias.copy_(torch.tensor([1.0, 0, 0, 0, 1.0, 0]).repeat(layer.out_features // 6))
    return layer


def check_points(points: torch.Tensor, num_frames: int) -> None:
    if not isinstance(points, torch.Tensor) or points.ndim != 4 or points.shape[-1] != 3:
        shape = tuple(points.shape) if isinstance(points, torch.Tensor) else type(points).__name__
        raise InputError(f"points must be (B, T, N, 3), got {shape}")
    if points.shape[0] == 0 or points.shape[2] == 0:
        raise InputError(f"points must have at least one sequence and one point per frame, got {tuple(points.shape)}")
    if points.shape[1] != num_frames:
        raise InputError(f"points must have {num_frames} frames, got {points.shape[1]}")
    if not torch.isfinite(points).all():
        raise InputError("points contain NaN or infinite values")
    largest = float(points.detach().abs().max())
    if largest > MAX_COORDINATE_M:
        raise InputError(
            f"points reach |coordinate| {largest:.3g}, far outside a body's range: H4D expects metres "
            f"with the global translation removed (millimetres? divide by 1000)"
        )


class PointEstimates(NamedTuple):
    """The per-point head's output for every input point (encoder.part_head)."""

    part_logits: torch.Tensor  # (B, T, N, J)
    canonical: torch.Tensor  # (B, T, N, 3) position on the canonical (template) body

    @classmethod
    def of_frames(cls, logits: torch.Tensor, canonical: torch.Tensor, shape: torch.Size) -> "PointEstimates":
        """From the head's (BT, N, J) / (BT, N, 3) outputs, for points of shape (B, T, N, 3)."""
        return cls(logits.reshape(*shape[:3], -1), canonical.reshape(*shape[:3], 3))


class PointPartHead(nn.Module):
    """Per point: [its last PointNet features, its coordinates, optionally the frame's
    max-pooled descriptor] -> body-part logits (J) and canonical position (3), by an MLP
    shared over points (`layers` hidden layers of width `hidden`)."""

    def __init__(self, in_features: int, hidden: int, num_parts: int, layers: int = 1, use_global: bool = False):
        super().__init__()
        # the first layer on cat([features, xyz, pooled]) as separate matmuls: the (M, N, C + 3)
        # copy is as large as the features themselves, and the pooled term is one row per cloud
        self.hidden = nn.Linear(in_features, hidden)
        self.from_points = nn.Linear(3, hidden, bias=False)
        self.from_global = nn.Linear(in_features, hidden, bias=False) if use_global else None
        self.deeper = nn.ModuleList([nn.Linear(hidden, hidden) for _ in range(layers - 1)])
        self.out = nn.Linear(hidden, num_parts + 3)
        self.num_parts = num_parts

    def forward(self, features: torch.Tensor, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """features (M, N, C), points (M, N, 3) -> logits (M, N, J), canonical (M, N, 3)."""
        hidden = self.hidden(features).add_(self.from_points(points))
        if self.from_global is not None:
            hidden = hidden.add_(self.from_global(features.max(dim=1, keepdim=True).values))
        hidden = torch.relu(hidden)
        for layer in self.deeper:
            hidden = torch.relu(layer(hidden))
        out = self.out(hidden)
        return out[..., : self.num_parts], out[..., self.num_parts :]


class GRUTemporalEncoder(nn.Module):
    """Per-frame PointNet features, then one GRU per code (motion, auxiliary); optionally a
    per-frame pose read-out whose rotations also feed the motion GRU, and a per-point
    part / canonical-position head those rotations are fitted from (encoder.part_head)."""

    def __init__(
        self,
        config: H4DConfig,
        motion_dim: int,
        parents: tuple[int, ...] | None = None,
        part_template: tuple[torch.Tensor, torch.Tensor] | None = None,
    ):
        super().__init__()
        enc = self.encoder_config = config.encoder
        self.frame_pointnet = ShallowPointNet(
            enc.frame_feature,
            hidden=enc.frame_hidden,
            num_layers=enc.frame_layers,
            pool_width=enc.frame_pool_width or None,
            local_k=enc.frame_local_k,
        )
        self.num_joints = config.pose_dim // 3
        self.frame_pose = self.frame_pose_residual = self.part_head = None
        motion_in = enc.frame_feature
        if enc.part_head:
            if parents is None or len(parents) != self.num_joints:
                raise InputError(f"encoder.part_head needs the body's {self.num_joints}-joint kinematic tree")
            self.parents = tuple(int(p) for p in parents)
            self.part_grid = None
            if enc.part_assignment == "canonical":
                if part_template is None:
                    raise InputError("encoder.part_assignment=canonical needs the template body and its parts")
                self.part_grid = TemplatePartGrid(*part_template)
            self.part_head = PointPartHead(
                enc.frame_pool_width or enc.frame_hidden,
                enc.part_head_hidden,
                self.num_joints,
                enc.part_head_layers,
                enc.part_head_global,
            )
            # a residual rotation per joint on top of the fit, exactly the identity at first
            self.frame_pose_residual = nn.Linear(enc.frame_feature, 6 * self.num_joints)
            with torch.no_grad():
                self.frame_pose_residual.weight.zero_()
                self.frame_pose_residual.bias.copy_(torch.tensor([1.0, 0, 0, 0, 1.0, 0]).repeat(self.num_joints))
            motion_in += 9 * self.num_joints
        elif enc.frame_pose_head:
            if not enc.landmarks:  # with landmarks the rotations come from the body fit
                self.frame_pose = rest_pose_readout(nn.Linear(enc.frame_feature, 6 * self.num_joints))
            motion_in += 9 * self.num_joints
        self.motion_gru = GRUHead(motion_in, motion_dim, enc.gru_hidden, enc.gru_layers, relu=True)
        self.aux_gru = GRUHead(enc.frame_feature, config.aux_dim, enc.gru_hidden, enc.gru_layers, relu=True)

    def forward(
        self, points: torch.Tensor, rotations: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, PointEstimates | None]:
        """points (B, T, N, 3) -> c_m (B, K), c_a (B, A), per-frame rotations (B, T, J, 3, 3)
        or None, per-point estimates or None. Given `rotations` (B, T, J, 3, 3) (the landmark
        fit's) are used instead of the network's own per-frame read-out."""
        batch, frames = points.shape[:2]
        flat, frame_features, per_point = self._frames(points)
        frame_features = frame_features.reshape(batch, frames, -1)  # (B, T, F)
        motion_in, estimates = frame_features, None
        if rotations is not None:
            if tuple(rotations.shape) != (batch, frames, self.num_joints, 3, 3):
                raise InputError(
                    f"per-frame rotations must be {(batch, frames, self.num_joints, 3, 3)}, "
                    f"got {tuple(rotations.shape)}"
                )
        elif self.part_head is not None:
            logits, canonical = self.part_head(per_point, flat)  # (BT, N, J), (BT, N, 3)
            # hard assignments: a soft one lets every point leak a little weight into every
            # part, and far-away points then dominate a small part's covariance
            labels = logits.detach().argmax(-1) if self.part_grid is None else self.part_grid(canonical)
            assigned = nn.functional.one_hot(labels, self.num_joints).to(flat.dtype)
            fitted = part_rotations(flat, canonical, assigned, self.parents)  # (BT, J, 3, 3), under no_grad
            residual = rotation_6d_to_matrix(self.frame_pose_residual(frame_features).reshape(-1, self.num_joints, 6))
            rotations = (fitted @ residual).reshape(batch, frames, self.num_joints, 3, 3)
            estimates = PointEstimates.of_frames(logits, canonical, points.shape)
        elif self.frame_pose is not None:
            rot6d = self.frame_pose(frame_features).reshape(batch, frames, self.num_joints, 6)
            rotations = rotation_6d_to_matrix(rot6d)  # (B, T, J, 3, 3)
        if rotations is not None:
            motion_in = torch.cat([frame_features, rotations.reshape(batch, frames, -1)], dim=-1)
        # The code is read at the last step, after the GRU has seen the whole window.
        return self.motion_gru(motion_in)[:, -1], self.aux_gru(frame_features)[:, -1], rotations, estimates

    def point_estimates(self, points: torch.Tensor) -> PointEstimates:
        """The per-point head alone (stage 0 trains it on frames): points (B, T, N, 3), any T."""
        if self.part_head is None:
            raise InputError("the per-point estimates need model.encoder.part_head")
        check_points(points, points.shape[1] if points.ndim == 4 else 0)
        flat, _, per_point = self._frames(points)
        return PointEstimates.of_frames(*self.part_head(per_point, flat), points.shape)

    def _frames(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """points (B, T, N, 3) -> the frames (BT, N, 3), their PointNet codes (BT, F) and
        per-point features (BT, N, C)."""
        flat = points.reshape(-1, *points.shape[2:])
        return (flat, *self.frame_pointnet.forward_with_points(flat))

    def widening_segments(self, stored: EncoderConfig) -> dict[str, Segments | None]:
        """The parameters (names relative to this module) that grow when frame_hidden,
        frame_pool_width or frame_feature grow from `stored`'s, each with the layout of its
        input (h4d.model.widen); empty when the two networks differ in anything else."""
        new = self.encoder_config
        if (stored.frame_layers, stored.frame_pose_head) != (new.frame_layers, new.frame_pose_head) or new.part_head:
            return {}
        h0, h1 = stored.frame_hidden, new.frame_hidden
        p0, p1 = stored.frame_pool_width or h0, new.frame_pool_width or h1
        f0, f1 = stored.frame_feature, new.frame_feature
        net = "frame_pointnet."
        segments: dict[str, Segments | None] = {
            net + "fc_pos.weight": None,
            net + "fc_pos.bias": None,
            net + "fc_c.weight": [(p0, p1)],
            net + "fc_c.bias": None,
        }
        for i in range(new.frame_layers):
            segments[f"{net}layers.{i}.bias"] = None
            # layer 0 reads fc_pos; the others read [features, max-pool of the features]
            segments[f"{net}layers.{i}.weight"] = None if i == 0 else [(h0, h1), (h0, h1)]
        segments["aux_gru.gru.weight_ih_l0"] = [(f0, f1)]
        if self.frame_pose is None:
            segments["motion_gru.gru.weight_ih_l0"] = [(f0, f1)]
        else:
            segments["frame_pose.weight"] = [(f0, f1)]
            segments["motion_gru.gru.weight_ih_l0"] = [(f0, f1), (9 * self.num_joints, 9 * self.num_joints)]
        return segments


class PointNetTemporalEncoder(nn.Module):
    """Ablation "-GRU Enc.": OFlow / 4D-CR's temporal PointNet, which reads point i of every
    frame as one (3T)-d point, i.e. it assumes correspondences the inputs do not have."""

    def __init__(self, config: H4DConfig, motion_dim: int):
        super().__init__()
        enc = config.encoder
        in_dim = 3 * config.num_frames
        self.motion_net = ResnetPointNet(motion_dim, in_dim, enc.spatial_hidden, enc.spatial_blocks)
        self.aux_net = ResnetPointNet(config.aux_dim, in_dim, enc.spatial_hidden, enc.spatial_blocks)

    def forward(self, points: torch.Tensor, rotations: None = None) -> tuple[torch.Tensor, torch.Tensor, None, None]:
        batch, frames, num_points, _ = points.shape
        stacked = points.permute(0, 2, 1, 3).reshape(batch, num_points, frames * 3)
        return self.motion_net(stacked), self.aux_net(stacked), None, None


class Rot6dPoseHead(nn.Module):
    """ResNet-PointNet -> 24 continuous 6D rotations -> axis-angle c_p (B, 72), starting at
    the rest pose (`rest_pose_readout`)."""

    def __init__(self, pose_dim: int, hidden: int, blocks: int):
        super().__init__()
        self.num_joints = pose_dim // 3
        self.net = ResnetPointNet(6 * self.num_joints, 3, hidden, blocks)
        rest_pose_readout(self.net.fc_c)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        rot6d = self.net(points).reshape(points.shape[0], self.num_joints, 6)
        return matrix_to_axis_angle(rotation_6d_to_matrix(rot6d)).reshape(points.shape[0], -1)


class CompositionalEncoder(nn.Module):
    def __init__(
        self,
        config: H4DConfig,
        motion_dim: int,
        parents: tuple[int, ...] | None = None,
        part_template: tuple[torch.Tensor, torch.Tensor] | None = None,
    ):
        """`parents`: the kinematic tree of the pose's joints (encoder.part_head needs it);
        `part_template`: the template vertices (V, 3) and their parts among the pose's
        joints (V,) (encoder.part_assignment=canonical needs them)."""
        super().__init__()
        enc = config.encoder
        self.num_frames = config.num_frames
        self.shape_encoder = (
            None if enc.landmarks else ResnetPointNet(config.shape_dim, 3, enc.spatial_hidden, enc.spatial_blocks)
        )
        self.landmark_net = None
        self.view_landmark_net = None  # encoder.view_landmarks: the estimator for one-sided input
        if enc.landmarks:  # c_s and c_p come from the landmark fit (H4D.fit_frames)
            self.pose_encoder = None
            self.landmark_net = LandmarkNet(
                LandmarkNetConfig(enc.landmark_point_widths, enc.landmark_global_width, enc.landmark_head_widths),
                NUM_LANDMARKS,
            )
            if enc.view_landmarks:
                self.view_landmark_net = LandmarkNet(
                    LandmarkNetConfig(
                        enc.view_landmark_point_widths, enc.view_landmark_global_width, enc.view_landmark_head_widths
                    ),
                    NUM_LANDMARKS,
                )
        elif enc.pose_from_frames:
            self.pose_encoder = None  # c_p is frame 0 of the per-frame rotations
        elif enc.pose_head == "rot6d":
            self.pose_encoder = Rot6dPoseHead(config.pose_dim, enc.spatial_hidden, enc.spatial_blocks)
        else:
            self.pose_encoder = ResnetPointNet(config.pose_dim, 3, enc.spatial_hidden, enc.spatial_blocks)
        if config.temporal_encoder == "gru":
            self.temporal = GRUTemporalEncoder(config, motion_dim, parents, part_template)
        else:
            self.temporal = PointNetTemporalEncoder(config, motion_dim)

    def forward(self, points: torch.Tensor, fitted: tuple[torch.Tensor, torch.Tensor] | None = None) -> Encoded:
        """points (B, T, N, 3) -> c_s (B, 10), c_p (B, 72), c_m (B, K), c_a (B, 128) and, with a
        per-frame pose head, the per-frame rotations (B, T, J, 3, 3). With encoder.landmarks,
        `fitted` = (betas (B, 10), rotations (B, T, J, 3, 3)) of the landmark fit gives c_s,
        c_p and the per-frame rotations."""
        check_points(points, self.num_frames)
        if (fitted is None) != (self.landmark_net is None):
            raise InputError("the landmark fit's shape and rotations are needed exactly when encoder.landmarks is on")
        first = points[:, 0]  # shape and initial pose need only frame 0
        c_m, c_a, rotations, estimates = self.temporal(points, None if fitted is None else fitted[1])
        if self.pose_encoder is None:
            c_p = matrix_to_axis_angle(rotations[:, 0]).reshape(points.shape[0], -1)
        else:
            c_p = self.pose_encoder(first)
        c_s = fitted[0] if fitted is not None else self.shape_encoder(first)
        return Encoded(c_s, c_p, c_m, c_a, rotations, estimates)


class Encoded(NamedTuple):
    c_s: torch.Tensor
    c_p: torch.Tensor
    c_m: torch.Tensor
    c_a: torch.Tensor
    frame_rotations: torch.Tensor | None  # (B, T, J, 3, 3), with encoder.frame_pose_head
    point_estimates: PointEstimates | None = None  # with encoder.part_head
