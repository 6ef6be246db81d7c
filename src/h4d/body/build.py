"""`h4d body build`: the open SMPL-format body ("open-smpl") from anny's CC0 assets.

Steps (each a function below):
1. sample adult anny phenotypes and pose each body into SMPL's T-pose (anny's own LBS);
2. PCA over the T-posed meshes -> v_template and 10 unit-variance shapedirs;
3. merge anny's 104-bone skinning weights into SMPL's 24 joints;
4. decimate to the target vertex count, carrying everything across by barycentric mapping;
5. fit a J_regressor that reproduces anny's joints for every sampled shape;
6. place the 21 vertex keypoints and the 24-part segmentation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from h4d.body.joints import NUM_BETAS, SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.io import save_npz_atomic, write_text_atomic


@dataclass
class BuildConfig:
    num_vertices: int = 6890  # target after decimation; 0 keeps anny's full mesh
    num_samples: int = 400  # phenotypes for the shape PCA and regressor fit
    seed: int = 0
    regressor_support: int = 512  # vertices per joint in the J_regressor


@dataclass
class TPosedSamples:
    vertices: np.ndarray  # (N, V, 3) T-posed, SMPL frame
    joints: np.ndarray  # (N, 24, 3)
    faces: np.ndarray  # (F, 3)
    weights: np.ndarray  # (V, 24) merged skinning weights
    mh_vertex_ids: np.ndarray  # (V,) index of each kept vertex in MakeHuman's hm08 base mesh


def tposed_samples(model, phen: dict, chunk: int = 50, main_component: bool = True) -> TPosedSamples:
    """T-posed anny bodies for phenotypes `phen` in SMPL's frame. With `main_component`
    only the main surface is kept (anny's mesh also carries eyeballs and a mouth cavity,
    closed shells inside the head that would break inside/outside tests)."""
    from h4d.body import anny_source as A

    num_samples = len(next(iter(phen.values())))
    bone_joint = A.bone_to_joint_map(list(model.bone_labels), list(model.bone_parents))
    joint_bone = [list(model.bone_labels).index(A.SMPL_FROM_ANNY_BONE[n]) for n in SMPL_JOINT_NAMES]
    conv = torch.as_tensor(A.ANNY_TO_SMPL)
    verts, joints = [], []
    faces = None
    for start in tqdm(range(0, num_samples, chunk), desc="T-posing anny bodies", unit="chunk"):
        ph = {k: v[start : start + chunk] for k, v in phen.items()}
        rest = A.rest_bodies(model, ph)
        out = A.pose_anny(model, rest, A.tpose_world_deltas(model, rest.rest_bone_poses), ph)
        verts.append((out["vertices"] @ conv.T).numpy())
        joints.append((out["bone_poses"][:, joint_bone, :3, 3] @ conv.T).numpy())
        faces = rest.faces
    vertices = np.concatenate(verts)
    if main_component:
        keep, faces = _main_component(vertices[0], faces)
    else:
        keep = np.arange(vertices.shape[1])
    weights = np.zeros((model.template_vertices.shape[0], 24))
    idx = model.vertex_bone_indices.cpu().numpy()
    w = model.vertex_bone_weights.cpu().numpy()
    np.add.at(weights, (np.arange(len(idx))[:, None].repeat(idx.shape[1], 1), bone_joint[idx]), w)
    weights = weights[keep] / weights[keep].sum(1, keepdims=True)
    mh_ids = model.base_mesh_vertex_indices.cpu().numpy()[keep]
    return TPosedSamples(vertices[:, keep], np.concatenate(joints), faces, weights, mh_ids)


def _main_component(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(faces))
    main = np.bincount(labels).argmax()
    kept_faces = faces[labels == main]
    keep = np.unique(kept_faces)
    remap = np.full(len(vertices), -1)
    remap[keep] = np.arange(len(keep))
    return keep, remap[kept_faces]


def shape_pca(vertices: np.ndarray, num_betas: int = NUM_BETAS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, V, 3) -> v_template (V,3), shapedirs (V,3,K) with unit-variance betas, and the
    explained-variance ratios of all components."""
    n, v, _ = vertices.shape
    flat = vertices.reshape(n, -1)
    mean = flat.mean(0)
    _, s, vt = np.linalg.svd(flat - mean, full_matrices=False)
    std = s / np.sqrt(n - 1)
    shapedirs = (vt[:num_betas] * std[:num_betas, None]).T.reshape(v, 3, num_betas)
    ratio = s**2 / (s**2).sum()
    return mean.reshape(v, 3), shapedirs, ratio


def betas_of(vertices: np.ndarray, v_template: np.ndarray, shapedirs: np.ndarray) -> np.ndarray:
    """Least-squares betas (N, K) of meshes (N, V, 3) in a shape space."""
    basis = shapedirs.reshape(-1, shapedirs.shape[-1])
    return np.linalg.lstsq(basis, (vertices - v_template).reshape(len(vertices), -1).T, rcond=None)[0].T


def decimate(
    vertices: np.ndarray, faces: np.ndarray, target: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Quadric decimation to about `target` vertices. Returns the new faces and, for each
    new vertex, the original triangle's vertex ids (V', 3) and barycentric weights (V', 3)
    of its closest point on the original surface."""
    import fast_simplification
    import trimesh

    reduction = 1.0 - target / len(vertices)
    for aggressiveness in (7, 5, 3):  # the gentlest setting that keeps the surface closed
        new_v, new_f = fast_simplification.simplify(
            vertices.astype(np.float32), faces.astype(np.int32), reduction, agg=aggressiveness
        )
        if trimesh.Trimesh(new_v, new_f, process=False).is_watertight:
            break
    else:
        raise RuntimeError(f"decimation to {target} vertices did not give a closed mesh")
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    closest, _, tri = trimesh.proximity.closest_point(mesh, new_v.astype(np.float64))
    corner_ids = faces[tri]
    bary = trimesh.triangles.points_to_barycentric(vertices[corner_ids], closest)
    bary = np.clip(bary, 0.0, 1.0)
    bary /= bary.sum(1, keepdims=True)
    return new_f.astype(np.int64), corner_ids, bary, closest


def interpolate(values: np.ndarray, corner_ids: np.ndarray, bary: np.ndarray, axis: int = 0) -> np.ndarray:
    """Barycentric interpolation of per-vertex `values` along `axis`."""
    moved = np.moveaxis(values, axis, 0)
    out = np.einsum("vk,vk...->v...", bary, moved[corner_ids])
    return np.moveaxis(out, 0, axis)


def fit_joint_regressor(vertices: np.ndarray, joints: np.ndarray, support: int, ridge: float = 1e-10) -> np.ndarray:
    """J_regressor (24, V) with rows summing to 1 (translation invariant), each joint a
    combination of its `support` nearest vertices in the mean T-pose, fitted by
    equality-constrained ridge regression to anny's joints over all sampled shapes.

    Nonnegative weights (SMPL's choice) cannot place anny's spine joints, which sit
    near the back surface, to better than ~3 cm from their nearest vertices; signed
    weights over a wider support reach sub-millimetre mean error (build report).
    """
    n, v, _ = vertices.shape
    mean_v, mean_j = vertices.mean(0), joints.mean(0)
    regressor = np.zeros((joints.shape[1], v))
    for j in range(joints.shape[1]):
        ids = np.argsort(((mean_v - mean_j[j]) ** 2).sum(1))[:support]
        # rows: every sample and axis; columns: support vertices
        a = vertices[:, ids, :].transpose(0, 2, 1).reshape(-1, support)
        b = joints[:, j, :].reshape(-1)
        kkt = np.zeros((support + 1, support + 1))
        kkt[:support, :support] = a.T @ a + ridge * n * np.eye(support)
        kkt[:support, support] = 1.0
        kkt[support, :support] = 1.0
        rhs = np.concatenate([a.T @ b, [1.0]])
        regressor[j, ids] = np.linalg.solve(kkt, rhs)[:support]
    return regressor


def vertex_keypoints(vertices: np.ndarray, weights: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """The 21 vertex keypoints (h4d.body.joints.VERTEX_KEYPOINT_NAMES) on a T-posed mesh
    (Y up, facing +Z, left at +X), chosen by extremal rules on the relevant body part."""
    part = weights.argmax(1)
    J = {name: joints[i] for i, name in enumerate(SMPL_JOINT_NAMES)}
    head = np.where(part == SMPL_JOINT_NAMES.index("head"))[0]

    def extreme(ids, direction, near=None, radius=None):
        ids = np.asarray(ids)
        if near is not None:
            ids = ids[np.linalg.norm(vertices[ids] - near, axis=1) < radius]
        return int(ids[np.argmax(vertices[ids] @ np.asarray(direction, dtype=float))])

    hv = vertices[head]
    head_center = hv.mean(0)
    face_height = head_center[1]
    nose = extreme(head, [0, 0.3, 1], near=np.array([head_center[0], face_height, hv[:, 2].max()]), radius=0.05)
    nose = extreme(head, [0, 0, 1], near=vertices[nose], radius=0.03)
    out = [nose]
    eye_y = vertices[nose][1] + 0.035
    for sign in (-1, 1):  # right eye (-X) first, as smplx
        target = np.array([head_center[0] + sign * 0.032, eye_y, vertices[nose][2] - 0.025])
        out.append(int(head[np.argmin(np.linalg.norm(hv - target, axis=1))]))
    for sign in (-1, 1):  # ears: most lateral head vertex at eye height
        band = head[np.abs(hv[:, 1] - eye_y + 0.01) < 0.025]
        out.append(extreme(band, [sign, 0, 0]))
    for side in ("left", "right"):
        foot = np.where(
            np.isin(part, [SMPL_JOINT_NAMES.index(f"{side}_ankle"), SMPL_JOINT_NAMES.index(f"{side}_foot")])
        )[0]
        sign = 1 if side == "left" else -1
        sole = foot[vertices[foot][:, 1] < joints[SMPL_JOINT_NAMES.index(f"{side}_foot")][1] + 0.03]
        toes = sole[vertices[sole][:, 2] > np.percentile(vertices[sole][:, 2], 85)]
        out.append(extreme(toes, [-sign * 0.4, 0, 1]))  # big toe: medial front
        out.append(extreme(toes, [sign * 1.0, 0, 0.6]))  # small toe: lateral front
        out.append(extreme(foot, [0, -0.3, -1]))  # heel
    for side in ("left", "right"):
        sign = 1 if side == "left" else -1
        hand = np.where(part == SMPL_JOINT_NAMES.index(f"{side}_hand"))[0]
        wrist = J[f"{side}_wrist"]
        hv_ = vertices[hand]
        # thumb: most forward (+Z) hand vertex; fingers: extreme along the arm among bands of Z
        out.append(extreme(hand, [sign * 0.3, 0, 1]))
        far = hand[np.abs(hv_[:, 0] - wrist[0]) > 0.06]
        zs = vertices[far][:, 2]
        edges = np.quantile(zs, [0.0, 0.25, 0.5, 0.75, 1.0])
        # index (front) to pinky (back): four bands along Z, most distal vertex in each
        for k in range(3, -1, -1):
            band = far[(zs >= edges[k]) & (zs <= edges[k + 1])]
            out.append(extreme(band, [sign, 0, 0]))
    return np.array(out, dtype=np.int64)


def build_open_smpl(cfg: BuildConfig, out_path: Path, samples: TPosedSamples | None = None, model=None) -> dict:
    """Build and save one open-smpl file; returns the build report."""
    from h4d.body import anny_source as A

    if samples is None:
        model = model or A.load_anny()
        samples = tposed_samples(model, A.sample_adult_phenotypes(model, cfg.num_samples, cfg.seed))
    verts, faces, weights = samples.vertices, samples.faces, samples.weights
    v_template, shapedirs, ratio = shape_pca(verts)
    report: dict = {"anny_vertices": int(verts.shape[1])}
    if cfg.num_vertices and cfg.num_vertices < verts.shape[1]:
        faces, corner_ids, bary, _ = decimate(v_template, faces, cfg.num_vertices)
        verts = interpolate(verts, corner_ids, bary, axis=1)
        v_template = interpolate(v_template, corner_ids, bary)
        shapedirs = interpolate(shapedirs, corner_ids, bary)
        weights = interpolate(weights, corner_ids, bary)
        weights /= weights.sum(1, keepdims=True)
        mh_corners = samples.mh_vertex_ids[corner_ids]
    else:
        mh_corners = np.repeat(samples.mh_vertex_ids[:, None], 3, 1)
        bary = np.tile([1.0, 0.0, 0.0], (len(v_template), 1))
    regressor = fit_joint_regressor(verts, samples.joints, cfg.regressor_support)
    joint_err = np.linalg.norm(np.einsum("jv,nvc->njc", regressor, verts) - samples.joints, axis=-1)
    keypoint_ids = vertex_keypoints(v_template, weights, regressor @ v_template)
    num_v = len(v_template)
    kintree = np.stack([np.array(SMPL_PARENTS), np.arange(24)]).astype(np.int64)
    kintree[0, 0] = -1
    arrays = dict(
        v_template=v_template.astype(np.float32),
        shapedirs=shapedirs.astype(np.float32),
        posedirs=np.zeros((num_v, 3, 207), np.float32),
        J_regressor=regressor.astype(np.float32),
        weights=weights.astype(np.float32),
        kintree_table=kintree,
        f=faces.astype(np.int32),
        keypoint_vertex_ids=keypoint_ids,
        part_ids=weights.argmax(1).astype(np.int8),
        # each vertex as a barycentric point on MakeHuman's hm08 base mesh (the
        # makehuman companion file and .mhclo garments use that vertex order)
        mh_corner_ids=mh_corners.astype(np.int32),
        mh_barycentric=bary.astype(np.float32),
    )
    save_npz_atomic(out_path, **arrays)
    import trimesh

    mesh = trimesh.Trimesh(v_template, faces, process=False)
    report.update(
        vertices=num_v,
        faces=int(len(faces)),
        watertight=bool(mesh.is_watertight),
        samples=int(len(verts)),
        explained_variance_10=float(ratio[:NUM_BETAS].sum()),
        explained_variance=[float(r) for r in ratio[:NUM_BETAS]],
        joint_regressor_error_mm_mean=float(joint_err.mean() * 1000),
        joint_regressor_error_mm_max=float(joint_err.max() * 1000),
        height_m=float(v_template[:, 1].max() - v_template[:, 1].min()),
        file_bytes=int(Path(out_path).stat().st_size),
    )
    return report


def build_makehuman_companion(mh_samples: TPosedSamples, betas: np.ndarray, out_path: Path) -> dict:
    """The full hm08 mesh (19,158 vertices incl. helper geometry, the order .mhclo files
    refer to) in open-smpl's canonical T-pose, with shapedirs regressed on open-smpl's
    betas so that garments can be fitted to any open-smpl shape without anny."""
    n = len(betas)
    design = np.hstack([np.ones((n, 1)), betas])  # (N, 1+K)
    flat = mh_samples.vertices.reshape(n, -1)
    coef, *_ = np.linalg.lstsq(design, flat, rcond=None)
    fit = design @ coef
    err = np.linalg.norm((fit - flat).reshape(n, -1, 3), axis=-1)
    v_template = coef[0].reshape(-1, 3)
    shapedirs = coef[1:].T.reshape(-1, 3, betas.shape[1])
    save_npz_atomic(
        out_path,
        v_template=v_template.astype(np.float32),
        shapedirs=shapedirs.astype(np.float32),
        weights=mh_samples.weights.astype(np.float16),
        f=mh_samples.faces.astype(np.int32),
    )
    return {
        "vertices": int(len(v_template)),
        "shape_fit_error_mm_mean": float(err.mean() * 1000),
        "shape_fit_error_mm_p99": float(np.percentile(err, 99) * 1000),
        "file_bytes": int(Path(out_path).stat().st_size),
    }


def build_all(out_dir: Path, num_samples: int = 400, seed: int = 0, lite_vertices: int = 1200) -> dict:
    """Build open-smpl (6890 vertices), open-smpl-lite and the makehuman companion from
    one set of anny phenotypes."""
    from h4d.body import anny_source as A

    model = A.load_anny()
    phen = A.sample_adult_phenotypes(model, num_samples, seed)
    samples = tposed_samples(model, phen)
    reports = {}
    for name, nv in (("open-smpl", 6890), ("open-smpl-lite", lite_vertices)):
        cfg = BuildConfig(num_vertices=nv, num_samples=num_samples, seed=seed)
        reports[name] = build_open_smpl(cfg, Path(out_dir) / f"{name}.npz", samples=samples)
    v_template, shapedirs, _ = shape_pca(samples.vertices)
    betas = betas_of(samples.vertices, v_template, shapedirs)
    mh_model = A.load_anny(topology="makehuman")
    mh_samples = tposed_samples(mh_model, phen, main_component=False)
    reports["open-smpl-makehuman"] = build_makehuman_companion(
        mh_samples, betas, Path(out_dir) / "open-smpl-makehuman.npz"
    )
    write_text_atomic(Path(out_dir) / "build_report.json", json.dumps(reports, indent=2) + "\n")
    return reports
