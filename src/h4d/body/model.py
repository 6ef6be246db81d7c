"""`BodyModel`: an SMPL-format body (open-smpl, or a user's SMPL / SMPL-H file) as a
batched, differentiable torch module.

    body = BodyModel.load("open-smpl")            # shipped open body, or a path
    out = body(betas=(B,10), pose=(B,72), transl=(B,3), offsets=(B,V,3))
    out.vertices, out.joints, out.keypoints, out.v_shaped
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from h4d.body.files import load_body_arrays
from h4d.body.lbs import batch_rigid_transform, skin_vertices
from h4d.body.rotations import axis_angle_to_matrix
from h4d.errors import InputError


@dataclass
class BodyOutput:
    vertices: torch.Tensor  # (B, V, 3) posed, translated
    joints: torch.Tensor  # (B, J, 3) posed joints, translated
    keypoints: torch.Tensor  # (B, 45, 3) 24 joints + 21 vertex keypoints
    v_shaped: torch.Tensor  # (B, V, 3) canonical T-pose: template + shape (+ offsets)


@dataclass
class SequenceOutput:
    vertices: torch.Tensor | None  # (B, T, K, 3) naked posed vertices (K = V, or the asked subset)
    vertices_clothed: torch.Tensor | None  # (B, T, K, 3) with the canonical offsets, when given
    joints: torch.Tensor  # (B, T, J, 3)
    keypoints: torch.Tensor  # (B, T, 45, 3) from the naked body
    v_shaped: torch.Tensor  # (B, V, 3) naked canonical T-pose of each window


class BodyModel(nn.Module):
    """Linear blend skinning with SMPL's blend shapes.

    Clothing `offsets` are added to the shaped template BEFORE skinning (H4D's
    canonical-pose offsets); joints are regressed from the naked shaped body so that
    clothing never moves the skeleton.
    """

    def __init__(self, arrays: dict[str, np.ndarray], name: str = "custom", dtype: torch.dtype = torch.float32):
        super().__init__()
        self.name = name
        self.fingerprint = _fingerprint(arrays)
        as_t = lambda a: torch.as_tensor(np.asarray(a), dtype=dtype)  # noqa: E731
        v_template = as_t(arrays["v_template"])
        num_vertices = v_template.shape[0]
        shapedirs = as_t(arrays["shapedirs"])
        posedirs = as_t(arrays["posedirs"])
        self.num_betas = shapedirs.shape[-1]
        self.num_joints = int(arrays["weights"].shape[1])
        # Non-persistent: the arrays come from the body file, not from checkpoints, which
        # store the fingerprint instead (and stay small: posedirs alone is 17 MB).
        buffer = lambda name, value: self.register_buffer(name, value, persistent=False)  # noqa: E731
        buffer("v_template", v_template)
        buffer("shapedirs", shapedirs)  # (V, 3, S)
        self.has_posedirs = bool(posedirs.abs().max() > 0) if posedirs.numel() else False
        # (P, V*3), the layout SMPL's code multiplies with the pose feature; open-smpl's
        # are all zero, so it keeps none.
        posedirs = posedirs.reshape(num_vertices * 3, -1).T.contiguous() if self.has_posedirs else posedirs.new_zeros(0)
        buffer("posedirs", posedirs)
        buffer("J_regressor", as_t(arrays["J_regressor"]))  # (J, V)
        buffer("weights", as_t(arrays["weights"]))  # (V, J)
        buffer("faces", torch.as_tensor(np.asarray(arrays["f"]).astype(np.int64)))
        buffer("keypoint_vertex_ids", torch.as_tensor(arrays["keypoint_vertex_ids"].astype(np.int64)))
        buffer("segmentation", torch.as_tensor(arrays["part_ids"].astype(np.int64)))
        self.parents: tuple[int, ...] = tuple(int(p) for p in arrays["parents"])
        # The 24 joints of the 45 keypoints: SMPL's own, or for SMPL-H (52 joints) its first
        # 22 plus the index-finger roots (22, 37) standing in for SMPL's hand joints.
        self.keypoint_joint_ids = list(range(24)) if self.num_joints == 24 else list(range(22)) + [22, 37]

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, name_or_path: str | Path = "open-smpl", dtype: torch.dtype = torch.float32) -> "BodyModel":
        """Load a shipped body ("open-smpl", "open-smpl-lite") or an SMPL-format file."""
        arrays, name = load_body_arrays(name_or_path)
        return cls(arrays, name=name, dtype=dtype)

    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    @property
    def pose_dim(self) -> int:
        return 3 * self.num_joints

    # ------------------------------------------------------------------ geometry
    def shaped(self, betas: torch.Tensor) -> torch.Tensor:
        """(B, S') betas -> (B, V, 3) naked canonical vertices (extra betas are ignored)."""
        k = min(betas.shape[-1], self.num_betas)
        return self.v_template + torch.einsum("vcs,bs->bvc", self.shapedirs[..., :k], betas[..., :k])

    def rest_joints(self, betas: torch.Tensor | None = None) -> torch.Tensor:
        """T-pose joints (B, J, 3) for `betas` (B, S); the mean shape when None."""
        if betas is None:
            betas = self.v_template.new_zeros(1, self.num_betas)
        return torch.einsum("jv,bvc->bjc", self.J_regressor, self.shaped(betas))

    def forward(
        self,
        betas: torch.Tensor,
        pose: torch.Tensor,
        transl: torch.Tensor | None = None,
        offsets: torch.Tensor | None = None,
    ) -> BodyOutput:
        """betas (B, S), pose (B, 3J) axis-angle (a 72-d pose drives the first 24
        joints of a larger skeleton, the rest stay at rest), transl (B, 3),
        offsets (B, V, 3) canonical clothing offsets."""
        self._check_inputs(betas, pose, transl, offsets)
        batch = pose.shape[0]
        if betas.shape[0] == 1 and batch > 1:
            betas = betas.expand(batch, -1)
        # one frame per "window": the same kernel as every other caller
        out = self.forward_sequence(
            betas, pose[:, None], None if offsets is None else offsets[:, None], with_naked=offsets is None
        )
        vertices = (out.vertices if offsets is None else out.vertices_clothed)[:, 0]
        joints, keypoints = out.joints[:, 0], out.keypoints[:, 0]
        if transl is not None:
            vertices, joints, keypoints = (x + transl[:, None] for x in (vertices, joints, keypoints))
        v_shaped = out.v_shaped if offsets is None else out.v_shaped + offsets
        return BodyOutput(vertices=vertices, joints=joints, keypoints=keypoints, v_shaped=v_shaped)

    def forward_sequence(
        self,
        betas: torch.Tensor,
        poses: torch.Tensor,
        offsets: torch.Tensor | None = None,
        vertex_ids: torch.Tensor | None = None,
        with_naked: bool = True,
    ) -> "SequenceOutput":
        """Windows of frames sharing one shape: betas (B, S), poses (B, T, 72 or 3J),
        offsets (B, T, V, 3) or None, vertex_ids (K,) to skin only those vertices (all when None).

        Equals `forward` frame by frame (no translation), but the shape-dependent work
        (blend shapes, joint regression) runs once per window, and only the asked vertices
        are skinned: a training loss on a vertex subset costs a fraction of the full mesh.
        `with_naked=False` (with offsets) skips the naked vertices (`vertices` is then None);
        joints and keypoints always come from the naked body."""
        if betas.ndim != 2 or poses.ndim != 3 or poses.shape[0] != betas.shape[0]:
            raise InputError(
                f"betas must be (B, S) and poses (B, T, P), got {tuple(betas.shape)} and {tuple(poses.shape)}"
            )
        batch, frames = poses.shape[:2]
        if offsets is not None and tuple(offsets.shape) != (batch, frames, self.num_vertices, 3):
            raise InputError(f"offsets must be ({batch}, {frames}, {self.num_vertices}, 3), got {tuple(offsets.shape)}")
        flat = poses.reshape(batch * frames, -1)
        self._check_inputs(betas, flat[:batch] if frames else flat, None, None)
        flat = self.full_pose(flat)
        v_naked = self.shaped(betas)  # (B, V, 3), once per window
        joints_rest = torch.einsum("jv,bvc->bjc", self.J_regressor, v_naked)
        rot_mats = axis_angle_to_matrix(flat.reshape(batch * frames, self.num_joints, 3))
        expand = lambda x: x[:, None].expand(batch, frames, *x.shape[1:]).reshape(batch * frames, *x.shape[1:])  # noqa: E731
        joints, transforms = batch_rigid_transform(rot_mats, expand(joints_rest), self.parents)
        ids = vertex_ids
        kp_ids = self.keypoint_vertex_ids

        def skin(rest: torch.Tensor, which: torch.Tensor | None) -> torch.Tensor:
            """rest (B*T, K, 3) rest-pose points of vertices `which` (all when None)."""
            if self.has_posedirs:
                eye = torch.eye(3, dtype=flat.dtype, device=flat.device)
                feature = (rot_mats[:, 1:] - eye).reshape(batch * frames, -1)
                dirs = self.posedirs.reshape(self.posedirs.shape[0], -1, 3)
                dirs = dirs if which is None else dirs[:, which]
                rest = rest + (feature @ dirs.reshape(dirs.shape[0], -1)).reshape(rest.shape)
            weights = self.weights if which is None else self.weights[which]
            return skin_vertices(rest, weights, transforms)

        pick = lambda v: v if ids is None else v[:, ids]  # noqa: E731
        naked = skin(expand(pick(v_naked)), ids) if with_naked or offsets is None else None
        clothed = None
        if offsets is not None:
            clothed = skin(expand(pick(v_naked)) + pick(offsets.reshape(batch * frames, self.num_vertices, 3)), ids)
        vertex_kp = skin(expand(v_naked[:, kp_ids]), kp_ids)
        keypoints = torch.cat([joints[:, self.keypoint_joint_ids], vertex_kp], dim=1)
        unflat = lambda x: None if x is None else x.reshape(batch, frames, *x.shape[1:])  # noqa: E731
        return SequenceOutput(
            vertices=unflat(naked),
            vertices_clothed=unflat(clothed),
            joints=unflat(joints),
            keypoints=unflat(keypoints),
            v_shaped=v_naked,
        )

    def full_pose(self, pose: torch.Tensor) -> torch.Tensor:
        """(N, 72 or 3J) -> (N, 3J): a 72-d SMPL pose on a larger skeleton (SMPL-H: 52 joints)
        drives the 22 joints SMPL shares with it; SMPL's two hand joints have no SMPL-H
        counterpart (its joints 22+ are fingers), so those stay at rest. Every skinning path
        (forward, forward_sequence, the dataset's compose) goes through this one rule."""
        if pose.shape[-1] >= self.pose_dim:
            return pose
        shared = pose[:, : 3 * 22]
        return torch.cat([shared, pose.new_zeros(pose.shape[0], self.pose_dim - shared.shape[-1])], dim=-1)

    def _check_inputs(self, betas, pose, transl, offsets) -> None:
        if pose.ndim != 2 or pose.shape[-1] not in (72, self.pose_dim):
            raise InputError(f"pose must be (B, 72) or (B, {self.pose_dim}), got {tuple(pose.shape)}")
        batch = pose.shape[0]
        if betas.ndim != 2 or betas.shape[0] not in (1, batch):
            raise InputError(f"betas must be (B, S) with B = {batch} or 1, got {tuple(betas.shape)}")
        if transl is not None and tuple(transl.shape) != (batch, 3):
            raise InputError(f"transl must be ({batch}, 3), got {tuple(transl.shape)}")
        if offsets is not None and tuple(offsets.shape) != (batch, self.num_vertices, 3):
            raise InputError(f"offsets must be ({batch}, {self.num_vertices}, 3), got {tuple(offsets.shape)}")


def _fingerprint(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for key in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "f", "parents"):
        a = np.ascontiguousarray(np.asarray(arrays[key]))
        h.update(key.encode())
        h.update(str(a.shape).encode())
        h.update(a.astype(np.float64 if a.dtype.kind == "f" else np.int64).tobytes())
    return h.hexdigest()[:16]
