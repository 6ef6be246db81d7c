"""The per-stage training objective as one module (so DistributedDataParallel can wrap it).

Stage 1: ||c_s - beta*||^2 + L1(LMM body, GT body).
Stage 2: ||c_s - beta*||^2 + L1(Motion-Comp body, GT body) + 30 L1(canonical offsets, GT offsets).
Optional direct terms (`LossWeights`, 0 in the paper config): rotation matrices of every
joint and of the root against the ground truth, c_m against `lmm.project` of the ground
truth, and the rest-pose surface of c_s against that of beta*.

`decode_for_training` is `H4D.decode` for the loss, except that Shape-Comp's graph decoder
may run on a subset of the frames (its GRU always sees all of them): on a CPU the decoder
is ~90 % of a stage-2 step, and the mean L1 over a random frame subset is an unbiased
estimate of the full-window term.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from h4d.body.lbs import axis_angle_to_matrix
from h4d.errors import InputError
from h4d.model.h4d import H4D, Codes
from h4d.model.losses import rest_surface_l1, rotation_l2, shape_l2, vertex_l1


@dataclass
class TrainingDecoded:
    poses: torch.Tensor  # (B, T, 72) final poses of the stage
    vertices_naked: torch.Tensor  # (B, T, V, 3) body with those poses (stage 1: the LMM body)
    keypoints: torch.Tensor  # (B, T, 45, 3)
    offsets: torch.Tensor | None  # (B, F, V, 3) canonical offsets of the frames `offset_frames`
    offset_frames: torch.Tensor | None  # (F,) frame indices of `offsets`


def decode_for_training(model: H4D, codes: Codes, stage: int, offset_frames: torch.Tensor | None = None,
                        vertex_ids: torch.Tensor | None = None) -> TrainingDecoded:
    """The naked body of all frames (only `vertex_ids` when given) and, in stage 2, the
    offsets of `offset_frames` (all when None)."""
    if stage not in (1, 2):
        raise InputError(f"stage must be 1 or 2, got {stage}")
    model._check_codes(codes)
    frames = model.config.num_frames
    if model.lmm is not None:
        poses = model.lmm.decode(codes.c_p, codes.c_m)
    else:
        poses = codes.c_p[:, None].expand(-1, frames, -1)
    offsets = None
    if stage == 2:
        if model.motion_comp is not None:
            poses = poses + model.motion_comp(codes.c_m, codes.c_a, poses)
        if model.shape_comp is not None:
            if offset_frames is None:
                offset_frames = torch.arange(frames, device=poses.device)
            offsets = model.shape_comp(codes.c_a, poses, offset_frames)
    else:
        offset_frames = None
    skinned = model._skin(codes.c_s, poses, None, vertex_ids)
    return TrainingDecoded(poses, skinned.vertices, skinned.keypoints, offsets, offset_frames if offsets is not None else None)


def stage_parameters(model: H4D, stage: int) -> list[tuple[str, nn.Parameter]]:
    """Stage 1 trains the shape, pose and motion encoders (the LMM is fixed; the auxiliary
    encoder, Motion-Comp and Shape-Comp have no loss term yet); stage 2 trains everything."""
    named = [(n, p) for n, p in model.named_parameters()]
    if stage == 2:
        return named
    return [(n, p) for n, p in named if n.startswith("encoder.") and ".aux_" not in n]


class TrainingObjective(nn.Module):
    """forward(batch) -> dict of loss terms and their weighted "total"."""

    def __init__(self, model: H4D, stage: int):
        super().__init__()
        self.model = model
        self.stage = stage
        self.weights = model.config.stage1_loss if stage == 1 else model.config.stage2_loss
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
    ) -> dict[str, torch.Tensor]:
        codes = self.model.encode(points)
        decoded = decode_for_training(self.model, codes, self.stage, offset_frames, vertex_ids)
        if vertex_ids is not None:
            vertices = vertices[:, :, vertex_ids]
        w = self.weights
        terms: dict[str, torch.Tensor] = {}
        if w.shape:
            terms["shape"] = shape_l2(codes.c_s, betas)
        if w.rest_vertices:
            terms["rest_vertices"] = rest_surface_l1(self.model.body.shapedirs, codes.c_s, betas)
        if w.frame_rotations:
            per_frame = self.model.frame_rotations()
            if per_frame is None or poses is None:
                raise InputError("the frame-rotation term needs model.encoder.frame_pose_head and the ground-truth poses")
            target = axis_angle_to_matrix(poses.reshape(*poses.shape[:2], -1, 3))
            # the root counts as much as all other joints together: it is the heading
            terms["frame_rotations"] = rotation_l2(per_frame, target) + rotation_l2(per_frame[:, :, :1], target[:, :, :1])
        if w.rotations or w.root_rotation or w.motion_code:
            if poses is None:
                raise InputError("the rotation and motion-code terms need the ground-truth poses")
            frames = poses.shape[1]
            predicted = axis_angle_to_matrix(decoded.poses.reshape(*decoded.poses.shape[:2], -1, 3))
            target = axis_angle_to_matrix(poses.reshape(*poses.shape[:2], -1, 3))
            if w.rotations:
                terms["rotations"] = rotation_l2(predicted, target)
            if w.root_rotation:
                terms["root_rotation"] = rotation_l2(predicted[:, :, :1], target[:, :, :1])
            if w.motion_code:
                if self.model.lmm is None:
                    raise InputError("the motion-code term needs the LMM (use_lmm)")
                _, target_code = self.model.lmm.project(poses[:, :frames])
                terms["motion_code"] = ((codes.c_m - target_code) ** 2).mean()
        body_weight = w.lmm_vertices if self.stage == 1 else w.motion_vertices
        if body_weight:
            terms["lmm_vertices" if self.stage == 1 else "motion_vertices"] = vertex_l1(decoded.vertices_naked, vertices)
        if self.stage == 2 and w.offsets:
            if decoded.offsets is None or offsets is None:
                raise InputError("the offset term needs Shape-Comp (use_shape_comp) and target offsets")
            terms["offsets"] = vertex_l1(decoded.offsets, offsets[:, decoded.offset_frames])
        if not terms:
            raise InputError(f"every loss weight of stage {self.stage} is zero")
        total = sum(getattr(w, name) * value for name, value in terms.items())
        return {**terms, "total": total}
