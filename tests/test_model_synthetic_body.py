"""A small SMPL-format body for the model tests: an icosphere with 24 joints, random
skinning weights and random blend shapes, wrapped in the project's BodyModel."""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from h4d.body.joints import SMPL_PARENTS
from h4d.body.model import BodyModel


def synthetic_body_arrays(subdivisions: int = 2, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.5)
    vertices = np.asarray(mesh.vertices) * np.array([0.4, 1.0, 0.25])  # a tall ellipsoid
    num_vertices = vertices.shape[0]
    # Joints spread along the vertical axis so that rotations move the surface visibly.
    joint_heights = np.linspace(-0.45, 0.45, 24)
    j_regressor = np.zeros((24, num_vertices))
    for j, height in enumerate(joint_heights):
        nearest = np.argsort(np.abs(vertices[:, 1] - height))[:6]
        j_regressor[j, nearest] = 1.0 / 6.0
    logits = -((vertices[:, None, 1] - joint_heights[None]) ** 2) / 0.01 + rng.normal(0, 0.1, (num_vertices, 24))
    weights = np.exp(logits - logits.max(axis=1, keepdims=True))
    weights /= weights.sum(axis=1, keepdims=True)
    return {
        "v_template": vertices,
        "shapedirs": rng.normal(0, 0.01, (num_vertices, 3, 10)),
        "posedirs": rng.normal(0, 0.001, (num_vertices, 3, 207)),
        "J_regressor": j_regressor,
        "weights": weights,
        "f": np.asarray(mesh.faces, dtype=np.int64),
        "kintree_table": np.stack([np.array(SMPL_PARENTS), np.arange(24)]),
        "parents": np.array(SMPL_PARENTS),
        "keypoint_vertex_ids": rng.choice(num_vertices, 21, replace=False),
        "part_ids": weights.argmax(axis=1),
    }


def synthetic_body(subdivisions: int = 2, seed: int = 0) -> BodyModel:
    return BodyModel(synthetic_body_arrays(subdivisions, seed), name="synthetic", dtype=torch.float32)


def test_synthetic_body_rest_pose_is_template_and_rotation_moves_it():
    body = synthetic_body(2)
    betas = torch.zeros(1, 10)
    rest = body(betas=betas, pose=torch.zeros(1, 72))
    assert torch.allclose(rest.vertices[0], body.v_template, atol=1e-6)
    bent = body(betas=betas, pose=torch.full((1, 72), 0.3))
    assert (bent.vertices - rest.vertices).abs().max() > 0.05
