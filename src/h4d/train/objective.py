"""The per-stage training objective as one module (so DistributedDataParallel can wrap it).

Stage 0 (encoder.part_head only): the per-point part cross-entropy and canonical distance
on single frames, nothing decoded.
Stage 1: ||c_s - beta*||^2 + L1(LMM body, GT body).
Stage 2: ||c_s - beta*||^2 + L1(Motion-Comp body, GT body) + 30 L1(canonical offsets, GT offsets).
Optional direct terms (`LossWeights`, 0 in the paper config): rotation matrices of every
joint and of the root against the ground truth, c_m against `lmm.project` of the ground
truth, and the rest-pose surface of c_s against that of beta*.

The loss decodes through `H4D.decode` with two unbiased cheaper estimates where the config
asks: Shape-Comp's graph decoder on a random subset of frames (`offset_frames`; on a CPU the
decoder is ~90 % of a stage-2 step) and the body L1 on a random subset of vertices.
"""

from __future__ import annotations

import torch
from torch import nn

from h4d.body.rotations import axis_angle_to_matrix
from h4d.errors import InputError
from h4d.model.h4d import H4D
from h4d.model.losses import rest_surface_l1, rotation_l2, shape_l2, vertex_l1


def trained_in_stage0(name: str) -> bool:
    """Stage 0 (encoder.part_head) trains the per-frame PointNet's per-point layers and the
    per-point head (not the pooled read-out fc_c, which no per-point term reaches: DDP needs
    every trained parameter to get a gradient)."""
    return name.startswith(("encoder.temporal.frame_pointnet.", "encoder.temporal.part_head.")) and not name.startswith(
        "encoder.temporal.frame_pointnet.fc_c."
    )


def trained_in_stage1(name: str) -> bool:
    """Whether stage 1 trains the parameter `name`: the shape, pose and motion encoders (the
    LMM is fixed; the auxiliary encoder, Motion-Comp and Shape-Comp have no loss term yet)."""
    return name.startswith("encoder.") and ".aux_" not in name


def stage_parameters(model: H4D, stage: int) -> list[tuple[str, nn.Parameter]]:
    """Stage 0 and 1 train the parameters `trained_in_stage0` / `trained_in_stage1` name;
    stage 2 trains everything."""
    named = [(n, p) for n, p in model.named_parameters()]
    if stage == 2:
        return named
    return [(n, p) for n, p in named if (trained_in_stage0 if stage == 0 else trained_in_stage1)(n)]


class TrainingObjective(nn.Module):
    """forward(batch) -> dict of loss terms and their weighted "total"."""

    def __init__(self, model: H4D, stage: int):
        super().__init__()
        self.model = model
        self.stage = stage
        # stage 0 uses stage 1's per-point weights and nothing else
        self.weights = model.config.stage2_loss if stage == 2 else model.config.stage1_loss
        if stage == 0 and not (
            model.config.encoder.part_head and (self.weights.point_parts or self.weights.point_canonical)
        ):
            raise InputError(
                "stage 0 pretrains the per-point head: it needs model.encoder.part_head and "
                "model.stage1_loss.point_parts or point_canonical > 0"
            )
        if stage == 1 and (self.weights.motion_vertices or self.weights.offsets):
            raise InputError("stage 1 has no Motion-Comp or offset terms; set model.stage1_loss accordingly")
        if stage == 2 and self.weights.lmm_vertices:
            raise InputError("stage 2 trains on the Motion-Comp body; model.stage2_loss.lmm_vertices must be 0")

    def forward(
        self,
        points: torch.Tensor,  # (B, T, N, 3)
        betas: torch.Tensor,  # (B, 10)
        vertices: torch.Tensor,  # (B, T, V, 3) GT naked body
        offsets: torch.Tensor | None = None,  # (B, T, V, 3) GT canonical offsets (stage 2)
        offset_frames: torch.Tensor | None = None,  # (F,) frames whose offsets are supervised
        poses: torch.Tensor | None = None,  # (B, T, 72) GT poses (the direct rotation / motion-code terms)
        vertex_ids: torch.Tensor | None = None,  # (K,) vertices whose L1 is supervised (all when None)
        point_parts: torch.Tensor | None = None,  # (B, T, N) long, GT body part of each point
        point_canonical: torch.Tensor | None = None,  # (B, T, N, 3) its GT template position
    ) -> dict[str, torch.Tensor]:
        if self.stage == 0:
            terms, monitors = self._point_terms(
                self.model.encoder.temporal.point_estimates(points), point_parts, point_canonical
            )
            return {**terms, "total": self._total(terms), **monitors}
        codes, encoded = self.model.encode_with_frames(points)
        per_frame = encoded.frame_rotations
        w = self.weights
        body_weight = w.lmm_vertices if self.stage == 1 else w.motion_vertices
        decoded = None  # e.g. pretraining the per-point head alone needs no body
        if w.rotations or w.root_rotation or body_weight or (self.stage == 2 and w.offsets):
            decoded = self.model.decode(
                codes, self.stage, with_clothed=False, offset_frames=offset_frames, vertex_ids=vertex_ids
            )
        if vertex_ids is not None:
            vertices = vertices[:, :, vertex_ids]
        terms: dict[str, torch.Tensor] = {}
        if w.shape:
            terms["shape"] = shape_l2(codes.c_s, betas)
        if w.rest_vertices:
            terms["rest_vertices"] = rest_surface_l1(self.model.body.shapedirs, codes.c_s, betas)
        if w.frame_rotations or w.rotations or w.root_rotation or w.motion_code:
            if poses is None:
                raise InputError("the rotation, frame-rotation and motion-code terms need the ground-truth poses")
            target = axis_angle_to_matrix(poses.reshape(*poses.shape[:2], -1, 3))  # (B, T, 24, 3, 3)
        if w.frame_rotations:
            if per_frame is None:
                raise InputError("the frame-rotation term needs model.encoder.frame_pose_head")
            # the root counts as much as all other joints together: it is the heading
            terms["frame_rotations"] = rotation_l2(per_frame, target) + rotation_l2(
                per_frame[:, :, :1], target[:, :, :1]
            )
        monitors: dict[str, torch.Tensor] = {}  # logged, not optimised
        if w.point_parts or w.point_canonical:
            point_terms, monitors = self._point_terms(encoded.point_estimates, point_parts, point_canonical)
            terms.update(point_terms)
        if w.rotations or w.root_rotation:
            predicted = axis_angle_to_matrix(decoded.poses.reshape(*decoded.poses.shape[:2], -1, 3))
            if w.rotations:
                terms["rotations"] = rotation_l2(predicted, target)
            if w.root_rotation:
                terms["root_rotation"] = rotation_l2(predicted[:, :, :1], target[:, :, :1])
        if w.motion_code:
            if self.model.lmm is None:
                raise InputError("the motion-code term needs the LMM (use_lmm)")
            _, target_code = self.model.lmm.project(poses)
            terms["motion_code"] = ((codes.c_m - target_code) ** 2).mean()
        if body_weight:
            terms["lmm_vertices" if self.stage == 1 else "motion_vertices"] = vertex_l1(
                decoded.vertices_naked, vertices
            )
        if self.stage == 2 and w.offsets:
            if decoded.offsets is None or offsets is None:
                raise InputError("the offset term needs Shape-Comp (use_shape_comp) and target offsets")
            target = offsets if decoded.offset_frames is None else offsets[:, decoded.offset_frames]
            terms["offsets"] = vertex_l1(decoded.offsets, target)
        if not terms:
            raise InputError(f"every loss weight of stage {self.stage} is zero")
        return {**terms, "total": self._total(terms), **monitors}

    def _total(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        return sum(getattr(self.weights, name) * value for name, value in terms.items())

    def _point_terms(
        self, estimates, point_parts: torch.Tensor | None, point_canonical: torch.Tensor | None
    ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        """The per-point terms, and the part accuracy (a monitor) when parts are classified."""
        w = self.weights
        if estimates is None:
            raise InputError("the per-point terms need model.encoder.part_head")
        if point_parts is None or point_canonical is None:
            raise InputError("the per-point terms need points sampled with their correspondences (training windows)")
        terms: dict[str, torch.Tensor] = {}
        if w.point_parts:
            logits = estimates.part_logits
            terms["point_parts"] = nn.functional.cross_entropy(
                logits.reshape(-1, logits.shape[-1]), point_parts.reshape(-1)
            )
        if w.point_canonical:
            terms["point_canonical"] = (estimates.canonical - point_canonical).norm(dim=-1).mean()
        accuracy = (
            {"point_part_accuracy": (logits.detach().argmax(-1) == point_parts).float().mean()} if w.point_parts else {}
        )
        return terms, accuracy
