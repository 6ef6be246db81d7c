"""A body sequence as a skinned, animated glTF 2.0 binary: the 24-joint skeleton as an
armature that plays (Blender imports it as an armature with its action), per-frame joint
rotations and root translation, and the per-frame rest-space vertex offsets (clothing, pose
blend shapes) as morph targets.

    write_glb_skinned(path, rest_vertices, faces, weights, parents, rest_joints,
                      rotations (T, J, 3, 3), trans (T, 3), fps, rest_offsets=None)

glTF skinning is linear blend skinning: joint matrix_j = global transform of joint j times
its inverse bind matrix (the translation by -rest_joints[j]), which is SMPL's skinning
transform; with up to 8 influences per vertex (JOINTS_0/1, WEIGHTS_0/1: open-smpl has up to
6; three.js reads only the first 4, Blender all) the vertices are SMPL's to float precision.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.viz.gltf import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, UINT16, UINT32, GlbBuffer, write_glb

INFLUENCES_PER_SET = 4


def write_glb_skinned(
    path: str | Path,
    rest_vertices: np.ndarray,
    faces: np.ndarray,
    weights: np.ndarray,
    parents,
    rest_joints: np.ndarray,
    rotations: np.ndarray,
    trans: np.ndarray,
    fps: float = 30.0,
    rest_offsets: np.ndarray | None = None,
    joint_names: list[str] | None = None,
) -> Path:
    from scipy.spatial.transform import Rotation

    rest_vertices, weights = np.asarray(rest_vertices, np.float64), np.asarray(weights, np.float64)
    rest_joints, rotations, trans = (np.asarray(a, np.float64) for a in (rest_joints, rotations, trans))
    faces, parents = np.asarray(faces), [int(p) for p in parents]
    v, j, t = len(rest_vertices), len(parents), len(rotations)
    problems = []
    if rest_vertices.shape != (v, 3) or weights.shape != (v, j) or rest_joints.shape != (j, 3):
        problems.append(
            f"rest vertices {rest_vertices.shape}, weights {weights.shape}, rest joints {rest_joints.shape} "
            f"do not agree with {j} joints"
        )
    if rotations.shape != (t, j, 3, 3) or trans.shape != (t, 3) or t == 0:
        problems.append(f"rotations must be (T, {j}, 3, 3) and trans (T, 3), got {rotations.shape}, {trans.shape}")
    if rest_offsets is not None and np.shape(rest_offsets) != (t, v, 3):
        problems.append(f"rest offsets must be ({t}, {v}, 3), got {np.shape(rest_offsets)}")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= v:
        problems.append(f"faces must be (F, 3) indices below {v}")
    if parents[0] != -1 or any(not 0 <= p < i for i, p in enumerate(parents[1:], start=1)):
        problems.append("parents must list the root first (-1) and every parent before its children")
    if not problems and not all(np.isfinite(a).all() for a in (rest_vertices, weights, rotations, trans)):
        problems.append("inputs contain NaN or infinite values")
    if not fps > 0:
        problems.append(f"fps must be positive, got {fps}")
    if problems:
        raise InputError("; ".join(problems), path)

    buf = GlbBuffer()
    base = rest_vertices if rest_offsets is None else rest_vertices + rest_offsets[0]
    attributes = {"POSITION": buf.add(base.astype(np.float32), FLOAT, "VEC3", ARRAY_BUFFER, bounds=True)}
    order = np.argsort(-weights, axis=1)  # strongest influences first
    used = int(max(1, (weights > 0).sum(1).max()))
    sets = -(-used // INFLUENCES_PER_SET)
    top = (
        order[:, : sets * INFLUENCES_PER_SET]
        if order.shape[1] >= sets * INFLUENCES_PER_SET
        else np.pad(order, ((0, 0), (0, sets * INFLUENCES_PER_SET - order.shape[1])))
    )
    top_weights = np.take_along_axis(weights, top, 1) * (np.arange(top.shape[1]) < j)
    top_weights /= top_weights.sum(1, keepdims=True)
    top = np.where(top_weights > 0, top, 0)  # glTF: an unused influence slot is joint 0 with weight 0
    for k in range(sets):
        cols = slice(k * INFLUENCES_PER_SET, (k + 1) * INFLUENCES_PER_SET)
        attributes[f"JOINTS_{k}"] = buf.add(top[:, cols].astype(np.uint16), UINT16, "VEC4", ARRAY_BUFFER)
        attributes[f"WEIGHTS_{k}"] = buf.add(top_weights[:, cols].astype(np.float32), FLOAT, "VEC4", ARRAY_BUFFER)
    primitive = {
        "attributes": attributes,
        "mode": 4,
        "indices": buf.add(faces.astype(np.uint32).reshape(-1), UINT32, "SCALAR", ELEMENT_ARRAY_BUFFER),
    }
    mesh = {"primitives": [primitive], "name": "body"}

    names = joint_names or [f"joint_{i}" for i in range(j)]
    local = rest_joints - np.where(np.array(parents)[:, None] >= 0, rest_joints[np.maximum(parents, 0)], 0.0)
    joint_nodes = []
    for i in range(j):
        node = {"name": names[i], "translation": local[i].tolist()}
        kids = [1 + c for c, p in enumerate(parents) if p == i]
        if kids:
            node["children"] = kids
        joint_nodes.append(node)
    inverse_bind = np.tile(np.eye(4), (j, 1, 1))
    inverse_bind[:, :3, 3] = -rest_joints
    ibm = buf.add(inverse_bind.transpose(0, 2, 1).reshape(j, 16).astype(np.float32), FLOAT, "MAT4")  # column-major

    times = buf.add(np.arange(t, dtype=np.float32) / fps, FLOAT, "SCALAR")
    buf.accessors[times]["min"], buf.accessors[times]["max"] = [0.0], [float((t - 1) / fps)]
    samplers, channels = [], []

    def animate(node: int, path_name: str, values: np.ndarray, kind: str, interpolation: str = "LINEAR") -> None:
        samplers.append(
            {"input": times, "output": buf.add(values.astype(np.float32), FLOAT, kind), "interpolation": interpolation}
        )
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path_name}})

    quats = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_quat().reshape(t, j, 4)  # x, y, z, w as glTF
    for i in range(j):
        animate(1 + i, "rotation", quats[:, i], "VEC4")
    animate(1, "translation", rest_joints[0] + trans, "VEC3")
    if rest_offsets is not None and t > 1:
        primitive["targets"] = [
            {
                "POSITION": buf.add(
                    (rest_offsets[k] - rest_offsets[0]).astype(np.float32), FLOAT, "VEC3", ARRAY_BUFFER, bounds=True
                )
            }
            for k in range(1, t)
        ]
        mesh["weights"] = [0.0] * (t - 1)
        one_hot = np.zeros((t, t - 1), np.float32)
        one_hot[np.arange(1, t), np.arange(t - 1)] = 1.0
        animate(0, "weights", one_hot.reshape(-1), "SCALAR", "STEP")

    gltf = {
        "asset": {"version": "2.0", "generator": "h4d"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0, "skin": 0, "name": "body"}] + joint_nodes,
        "meshes": [mesh],
        "skins": [{"joints": list(range(1, j + 1)), "inverseBindMatrices": ibm, "skeleton": 1}],
        "animations": [{"name": "motion", "samplers": samplers, "channels": channels}],
    }
    return write_glb(path, gltf, buf)


def rest_space_offsets(posed_offsets_world: np.ndarray, weights: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """Per-frame rest-space offsets D (T, V, 3) from posed-space ones: with skinning linear in
    the rest position, posed = M_v (rest + D) for the vertex's blended transform M_v, so
    D = R_v^-1 (posed offset). transforms: SMPL's skinning transforms (T, J, 4, 4)."""
    blended = np.einsum("vj,tjab->tvab", weights, transforms[:, :, :3, :3])  # (T, V, 3, 3)
    return np.linalg.solve(blended, posed_offsets_world[..., None])[..., 0]
